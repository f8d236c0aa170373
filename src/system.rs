//! What the machine has: the memory a new allocation can take, which sizes are checked
//! against before they are allocated (`pipeline::memory`, the verifier's box limit).

/// The memory available to a new allocation, from the kernel (`MemAvailable`); `None` where
/// it cannot be read (not Linux), which leaves sizes unchecked.
pub fn available_memory() -> Option<usize> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// `bytes` as a reader takes it in: `3.2 GB`, `640 MB`.
pub fn describe_bytes(bytes: usize) -> String {
    let b = bytes as f64;
    match b {
        _ if bytes == usize::MAX => "more than 10^19 bytes".to_string(),
        _ if b >= 1e12 => format!("{b:.3e} bytes"),
        _ if b >= 1e9 => format!("{:.1} GB", b / 1e9),
        _ => format!("{:.0} MB", (b / 1e6).ceil()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_memory_available_is_read_on_linux() {
        if cfg!(target_os = "linux") {
            assert!(available_memory().is_some_and(|b| b > 1 << 20));
        }
    }

    #[test]
    fn bytes_are_described_in_their_unit() {
        assert_eq!(describe_bytes(3_200_000_000), "3.2 GB");
        assert_eq!(describe_bytes(640_000_000), "640 MB");
        assert_eq!(describe_bytes(usize::MAX), "more than 10^19 bytes");
    }
}
