//! Verify a network trained elsewhere through the library, as `zubov verify` does: SafeROA's
//! published network for the two-machine power system (`tests/peer/`), its inclusion at
//! the published c1, its decrease on a band that holds and on one that does not, and a
//! re-check of the certificate of the first proof.
//!
//! `cargo run --release --example verify_network`

use std::path::Path;
use zubov::nn::Mlp;
use zubov::problem::Problem;
use zubov::verify::certificate::check;
use zubov::verify::claims::{Claim, Function, ProblemView};
use zubov::verify::{verify_claim, Enclosure, Limits, Subject};

fn main() -> Result<(), String> {
    let peer = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peer");
    // Only [system], [safe] and [domain] matter for conditions on a given network.
    let problem = Problem::from_file_for_conditions(&peer.join("problem.toml")).map_err(|e| e.to_string())?;
    let network = Mlp::from_file(&peer.join("network.json"))?;
    let view = ProblemView::of(&problem);
    let subject = Subject { network: Some(network), nu: None, nu_weight: None };
    let c1 = 0.126953125;
    let claims = [
        Claim::Inclusion {
            level: c1,
            into: "21.9377*x1^2 + 21.6816*x1*x2 + 33.6321*x2^2".into(),
            bound: 0.8591392713297208,
            strict: true,
        },
        Claim::Decrease { function: Function::V, lo: c1, hi: 0.4765625, epsilon: 0.0 },
        Claim::Decrease { function: Function::V, lo: c1, hi: 0.478515625, epsilon: 0.0 },
    ];
    for claim in &claims {
        let verified = verify_claim(&view, &subject, claim, Enclosure::default(), &Limits::default())?;
        println!("{:<8} {}", verified.verdict(), claim.describe());
        for (condition, outcome) in &verified.outcomes {
            let stats = outcome.stats();
            println!("         {}: {} boxes in {:.2} s", condition.spec.name, stats.boxes, stats.seconds);
        }
        if let Some(certificate) = &verified.certificate {
            let rechecked = check(certificate)?;
            println!("         certificate re-checked: {} leaves in {:.2} s", rechecked.leaves, rechecked.seconds);
        }
    }
    Ok(())
}
