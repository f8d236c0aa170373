//! Deciding one box: enclosures of every atom, and what they prove. The search and the
//! checker both call `Evaluator::judge`, so a certificate is re-checked by the same rules
//! that produced it (but from the certificate's text alone).

use super::{Atom, Condition};
use crate::num::{Dual, Dual2, Interval, Scalar};

/// Call `$f::<N>(args)` with `N` the smallest supported dual width for dimension `$dim`, so
/// dual numbers carry no unused derivatives.
#[macro_export]
macro_rules! with_dual_width {
    ($dim:expr, $f:ident($($arg:expr),*)) => {
        match $dim {
            0 | 1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 | 6 => $f::<6>($($arg),*),
            _ => $f::<{ $crate::num::DUAL_MAX }>($($arg),*),
        }
    };
}
use crate::problem::expr::{Registers, Tape};

/// How a box's atoms are enclosed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Enclosure {
    /// The natural interval extension of the tape.
    Natural,
    /// The mean-value form h(c) + J(B)(B − c), J from `Dual<Interval>`.
    MeanValue,
    /// The mean-value form intersected with the natural extension, which the dual
    /// evaluation yields as its value part.
    Both,
    /// The second-order Taylor form h(c) + ∇h(c)·δ + ½ δᵀ H(B) δ (H from second-order dual
    /// numbers over the box) intersected with `Both`; for tapes that are twice differentiable
    /// (no abs, min, max, sign or step), `Both` otherwise. Its excess width scales with the
    /// function's curvature instead of the width of its interval gradient, which pays for
    /// itself where a decrease cancels two nearly equal terms (ν∘f − ν, V∘f − V). The
    /// default: tried only on boxes that `Both` leaves undecided.
    #[default]
    SecondOrder,
}

impl std::str::FromStr for Enclosure {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "natural" => Ok(Enclosure::Natural),
            "mean-value" => Ok(Enclosure::MeanValue),
            "both" => Ok(Enclosure::Both),
            "second-order" => Ok(Enclosure::SecondOrder),
            _ => Err(format!("enclosure is natural, mean-value, both or second-order, not {s}")),
        }
    }
}

/// The enclosures that closed a box: those of a first-order (`Dual<Interval>`) evaluation,
/// the natural extension and the mean-value form, or those with the second-order form too.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Form {
    FirstOrder,
    SecondOrder,
}

/// Which atoms a box was closed by: the premise's (one holds nowhere in the box), the
/// conclusions' (all hold everywhere in it), or both (all conclusions hold where the
/// premise does, by a multiplier on a premise bound: `Evaluator::proved_where_premise_holds`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Part {
    Premise,
    Conclusion,
    Whole,
}

/// How a box closed: a certificate's hint per leaf, so that the checker computes only the
/// enclosures that closed it (and falls back to all of them where the hint is wrong).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Closure {
    pub by: Part,
    pub form: Form,
}

impl Closure {
    /// The hint's letter: `c`/`C` the conclusions by the first/second-order enclosures,
    /// `p`/`P` the premise, `w`/`W` the conclusions where the premise holds.
    pub fn letter(self) -> char {
        match (self.by, self.form) {
            (Part::Conclusion, Form::FirstOrder) => 'c',
            (Part::Conclusion, Form::SecondOrder) => 'C',
            (Part::Premise, Form::FirstOrder) => 'p',
            (Part::Premise, Form::SecondOrder) => 'P',
            (Part::Whole, Form::FirstOrder) => 'w',
            (Part::Whole, Form::SecondOrder) => 'W',
        }
    }

    /// The closure whose `letter` is `c`, if any (the table is `letter`'s alone).
    pub fn from_letter(c: char) -> Option<Closure> {
        let forms = |by| [Form::FirstOrder, Form::SecondOrder].map(|form| Closure { by, form });
        [Part::Conclusion, Part::Premise, Part::Whole].into_iter().flat_map(forms).find(|h| h.letter() == c)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum BoxStatus {
    /// Some premise atom holds nowhere in the box; `above` when only because a premise
    /// value lies above its upper bound everywhere (a higher bound may reopen the box).
    PremiseInfeasible { above: bool, form: Form },
    /// Every conclusion atom holds on the whole box, or where `relies` says so, on the part
    /// of it where the premise holds.
    Proved { form: Form, relies: Relies },
    /// A point where the premise holds and a conclusion fails, confirmed by interval and
    /// f64 evaluation at the point.
    Counterexample(Vec<f64>),
    /// Undecided: split along this dimension.
    Split(usize),
    /// Undecided and too small to split.
    Stuck,
}

impl BoxStatus {
    /// How the box closed, if it did.
    pub fn closure(&self) -> Option<Closure> {
        match *self {
            BoxStatus::PremiseInfeasible { form, .. } => Some(Closure { by: Part::Premise, form }),
            BoxStatus::Proved { form, relies: Relies::Nothing } => Some(Closure { by: Part::Conclusion, form }),
            BoxStatus::Proved { form, .. } => Some(Closure { by: Part::Whole, form }),
            _ => None,
        }
    }
}

/// What a proof of the conclusions relies on besides the box: nothing, or the premise's
/// bounds, among them an upper one (which a higher bound would reopen, as it reopens a box
/// closed by a premise value above its bound).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relies {
    Nothing,
    LowerBounds,
    AnUpperBound,
}

/// How an enclosure relates to an atom's bounds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Relation {
    /// Every value satisfies the bounds.
    Inside,
    /// No value does.
    Outside,
    Straddles,
}

/// Whether no value of `e` reaches the atom's lower bound.
fn below_lower_bound(a: &Atom, e: Interval) -> bool {
    a.lo.is_some_and(|lo| if a.strict { e.hi <= lo } else { e.hi < lo })
}

/// Whether every value of `e` satisfies the atom's lower bound `lo`.
fn lower_bound_holds(a: &Atom, e: Interval, lo: f64) -> bool {
    if a.strict {
        lo < e.lo
    } else {
        lo <= e.lo
    }
}

/// Whether every value of `e` satisfies the atom's upper bound `hi`.
fn upper_bound_holds(a: &Atom, e: Interval, hi: f64) -> bool {
    if a.strict {
        e.hi < hi
    } else {
        e.hi <= hi
    }
}

fn relation(a: &Atom, e: Interval) -> Relation {
    let above_bad = |hi: f64| if a.strict { e.lo >= hi } else { e.lo > hi };
    if below_lower_bound(a, e) || a.hi.is_some_and(above_bad) {
        return Relation::Outside;
    }
    if a.lo.is_none_or(|lo| lower_bound_holds(a, e, lo)) && a.hi.is_none_or(|hi| upper_bound_holds(a, e, hi)) {
        return Relation::Inside;
    }
    Relation::Straddles
}

/// Whether an f64 value satisfies an atom (NaN satisfies nothing).
pub(crate) fn holds_f64(a: &Atom, v: f64) -> bool {
    let lo_ok = a.lo.is_none_or(|lo| if a.strict { lo < v } else { lo <= v });
    let hi_ok = a.hi.is_none_or(|hi| if a.strict { v < hi } else { v <= hi });
    !v.is_nan() && lo_ok && hi_ok
}

/// Boxes narrower than this fraction of the domain (in every splittable dimension) are
/// not split further.
const MIN_RELATIVE_WIDTH: f64 = 1e-13;

/// The second-order bounds over a box (each atom's value, gradient and Hessian enclosures
/// there), which the search keeps for the box's descendants (`Evaluator::judge_sharing`).
#[derive(Clone, Debug)]
pub struct Bounds<const N: usize> {
    bx: Vec<Interval>,
    hyper: Vec<Dual2<Interval, N>>,
}

impl<const N: usize> Bounds<N> {
    /// Bytes held, for the search's memory cap.
    pub fn size(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.bx.len() * std::mem::size_of::<Interval>()
            + self.hyper.len() * std::mem::size_of::<Dual2<Interval, N>>()
    }
}

/// Per-thread scratch for judging boxes of one condition.
pub struct Evaluator<'a, const N: usize> {
    cond: &'a Condition,
    /// The atoms judged (all of the condition's, or one part's) and their tape.
    tape: &'a Tape,
    atoms: &'a [Atom],
    /// How many of `atoms` are premise atoms (they come first).
    n_premise: usize,
    /// Whether the conclusions are among `atoms`, so that a box can be proved.
    concludes: bool,
    mode: Enclosure,
    iv_regs: Registers<Interval>,
    iv_out: Vec<Interval>,
    dual_regs: Registers<Dual<Interval, N>>,
    dual_out: Vec<Dual<Interval, N>>,
    /// h(c) and ∇h(c) at the box's centre, for the second-order form.
    at_centre: Vec<Dual<Interval, N>>,
    hyper_regs: Registers<Dual2<Interval, N>>,
    hyper_out: Vec<Dual2<Interval, N>>,
    /// Whether the second-order form applies (`SecondOrder` on a smooth tape).
    second_order: bool,
    /// Boxes judged, and how often the first-order forms were tried alone and closed
    /// the box (see `first_order_pays`).
    judged: u32,
    first_order_tries: u32,
    first_order_closes: u32,
    /// What `dual_out` and `hyper_out` hold: the bounds for this form, over this box, as
    /// the last dual evaluation (or `bound_over`, or `load`) left them.
    bounded: Option<Form>,
    bounded_over: Vec<Interval>,
    point_out: Vec<Interval>,
    enclosures: Vec<Interval>,
    f64_regs: Registers<f64>,
    f64_out: Vec<f64>,
    /// Which operations' values `centred` narrows (`Tape::read_by_nonlinear`).
    narrowed: Vec<bool>,
    /// The registers of `centre_duals`' evaluation: every operation's value and gradient at
    /// the centre, whose values `eval_hyper` narrows by (`centred`).
    centre_dual_regs: Registers<Dual<Interval, N>>,
}

impl<'a, const N: usize> Evaluator<'a, N> {
    /// An evaluator of all of `cond`'s atoms.
    pub fn new(cond: &'a Condition, mode: Enclosure) -> Self {
        Self::judging(cond, mode, cond.tape(), &cond.atoms, cond.n_premise, true)
    }

    /// An evaluator of one part of `cond` only, on its own tape (`Whole`: all of it): for
    /// the checker, which knows from a hint which part closes a leaf.
    pub fn of_part(cond: &'a Condition, mode: Enclosure, part: Part) -> Self {
        let np = cond.n_premise;
        match part {
            Part::Premise => Self::judging(cond, mode, &cond.premise_tape, &cond.atoms[..np], np, false),
            Part::Conclusion => Self::judging(cond, mode, &cond.conclusion_tape, &cond.atoms[np..], 0, true),
            Part::Whole => Self::new(cond, mode),
        }
    }

    fn judging(
        cond: &'a Condition,
        mode: Enclosure,
        tape: &'a Tape,
        atoms: &'a [Atom],
        n_premise: usize,
        concludes: bool,
    ) -> Self {
        let k = atoms.len();
        assert!(cond.dim() <= N || mode == Enclosure::Natural, "dual width {N} below the dimension");
        let second_order = mode == Enclosure::SecondOrder && tape.is_twice_differentiable();
        Evaluator {
            cond,
            tape,
            atoms,
            n_premise,
            concludes,
            mode,
            hyper_regs: Registers::new(),
            hyper_out: vec![Dual2::from_f64(0.0); k],
            second_order,
            judged: 0,
            first_order_tries: 0,
            first_order_closes: 0,
            bounded: None,
            bounded_over: Vec::new(),
            iv_regs: Registers::new(),
            iv_out: vec![Interval::ZERO; k],
            dual_regs: Registers::new(),
            dual_out: vec![Dual::from_f64(0.0); k],
            at_centre: vec![Dual::from_f64(0.0); k],
            point_out: vec![Interval::ZERO; k],
            enclosures: vec![Interval::ZERO; k],
            f64_regs: Registers::new(),
            f64_out: vec![0.0; k],
            narrowed: tape.read_by_nonlinear(),
            centre_dual_regs: Registers::new(),
        }
    }

    /// The enclosure of every atom over `bx` that this evaluator's mode computes (all of its
    /// forms, intersected), premise atoms first: for testing the forms' soundness.
    pub fn enclose(&mut self, bx: &[Interval]) -> Vec<Interval> {
        self.enclose_within(bx, bx)
    }

    /// As `enclose`, with the derivatives bounded over `outer` (`bound_over`), a box that
    /// contains `bx`: for testing that enclosures from an enclosing box's bounds are sound.
    pub fn enclose_within(&mut self, outer: &[Interval], bx: &[Interval]) -> Vec<Interval> {
        assert!(box_inside(bx, outer), "the box lies inside `outer`");
        let centre: Vec<f64> = bx.iter().map(|b| b.mid()).collect();
        if self.mode == Enclosure::Natural {
            self.tape.eval(bx, &mut self.iv_regs, &mut self.enclosures);
        } else {
            self.bound_over(outer, Form::SecondOrder);
            self.forms_from_bounds(bx, &centre, Form::SecondOrder);
        }
        self.enclosures.clone()
    }

    /// Decide `bx`. With `search` false (the checker), only closing is attempted: no
    /// counterexample search, and any undecided box is `Stuck`.
    pub fn judge(&mut self, bx: &[Interval], search: bool) -> BoxStatus {
        let tape = self.tape;
        let centre: Vec<f64> = bx.iter().map(|b| b.mid()).collect();
        // A separate natural pass before the dual one was measured not to pay for itself on
        // the peer benchmark (it rarely closes what the mean-value form would not).
        if self.mode == Enclosure::Natural {
            tape.eval(bx, &mut self.iv_regs, &mut self.iv_out);
            self.enclosures.copy_from_slice(&self.iv_out);
            // (A first-order evaluation's value part is this natural extension.)
            if let Some(closed) = self.closed(Form::FirstOrder, bx, &centre) {
                return closed;
            }
        }
        let gradients_known = self.mode != Enclosure::Natural;
        if gradients_known {
            self.judged += 1;
            if self.second_order && !self.first_order_pays() {
                // Straight to the second-order evaluation, whose value part is the
                // first-order one: the same enclosures, one dual evaluation fewer.
                self.eval_hyper(bx, &centre);
                self.first_order_forms(bx, &centre);
                if let Some(closed) = self.closed(Form::FirstOrder, bx, &centre) {
                    return closed;
                }
                self.second_order_form(bx, &centre);
            } else {
                self.first_order_tries += 1;
                self.eval_duals(bx, &centre);
                self.first_order_forms(bx, &centre);
                if let Some(closed) = self.closed(Form::FirstOrder, bx, &centre) {
                    self.first_order_closes += 1;
                    return closed;
                }
                // The second-order form only where the first-order one fails: it costs
                // about N + 1 times as much.
                if self.second_order {
                    self.eval_hyper(bx, &centre);
                    self.second_order_form(bx, &centre);
                }
            }
            if let Some(closed) = self.closed(Form::SecondOrder, bx, &centre) {
                return closed;
            }
        }
        if !search {
            return BoxStatus::Stuck;
        }
        if !gradients_known {
            let point: Vec<Interval> = centre.iter().map(|&c| Interval::point(c)).collect();
            self.tape.eval(&point, &mut self.iv_regs, &mut self.point_out);
        }
        if self.violated_at_centre(&centre) {
            return BoxStatus::Counterexample(centre);
        }
        if let Some(point) = self.boundary_points(bx, &centre).into_iter().find(|p| self.refutes(p)) {
            return BoxStatus::Counterexample(point);
        }
        match self.split_dimension(bx, gradients_known) {
            Some(d) => BoxStatus::Split(d),
            None => BoxStatus::Stuck,
        }
    }

    /// Close `bx` with the enclosures of `form` alone (the checker, following a hint): the
    /// closed status, or `None` where they leave it undecided. Not for natural mode.
    pub fn close_by(&mut self, bx: &[Interval], form: Form) -> Option<BoxStatus> {
        let centre: Vec<f64> = bx.iter().map(|b| b.mid()).collect();
        self.bound_over_centred(bx, &centre, form);
        // Bounding over `bx` itself evaluated its centre too (`eval_duals`, `eval_hyper`):
        // only the forms remain, not a second evaluation there (a sixth of a check's time).
        self.forms_at_evaluated_centre(bx, &centre, form);
        self.closed(form, bx, &centre)
    }

    /// Bound, over `outer`, the derivatives that the enclosures of `form` take over a box
    /// (the interval Jacobian and the natural enclosure, with the Hessian for `SecondOrder`),
    /// for `close_within` on boxes inside `outer`. A derivative's enclosure over `outer`
    /// encloses it over every box inside, so the mean-value and Taylor forms built from it
    /// stay sound there, if looser: the checker bounds them once over an ancestor of
    /// several leaves instead of once per leaf. Not for natural mode.
    pub fn bound_over(&mut self, outer: &[Interval], form: Form) {
        let centre: Vec<f64> = outer.iter().map(|b| b.mid()).collect();
        self.bound_over_centred(outer, &centre, form);
    }

    /// `bound_over`, given `outer`'s centre.
    fn bound_over_centred(&mut self, outer: &[Interval], centre: &[f64], form: Form) {
        debug_assert!(self.mode != Enclosure::Natural, "a hint names dual evaluations");
        if self.takes_hessians(form) {
            self.eval_hyper(outer, centre);
        } else {
            self.eval_duals(outer, centre);
        }
        // On a tape without second derivatives the second-order enclosures are the
        // first-order ones, so these bounds serve `form` either way.
        self.bounded = Some(form);
    }

    /// The second-order bounds of the box just judged, if its judgement computed them: for
    /// the search to keep for the box's descendants.
    pub fn bounds(&self, bx: &[Interval]) -> Option<Bounds<N>> {
        let hessians = self.second_order && self.bounded == Some(Form::SecondOrder);
        (hessians && self.bounded_over == bx).then(|| Bounds { bx: bx.to_vec(), hyper: self.hyper_out.clone() })
    }

    /// `judge` in the search, and where `bx` closed by the second-order form, how many of
    /// `ancestors`' bounds (nearest first) close it the same way from its own centre, as
    /// bits: bit ℓ for `ancestors[ℓ]`, up to the first that does not (a larger box's bounds
    /// are looser, so the rest would rarely close it). The certificate keeps these bits, so
    /// that the checker bounds the derivatives once over an ancestor for all the leaves it
    /// closes. The centre's values are those the judgement just computed, so a bit costs
    /// the forms alone.
    pub fn judge_sharing(&mut self, bx: &[Interval], ancestors: &[std::sync::Arc<Bounds<N>>]) -> (BoxStatus, u8) {
        let status = self.judge(bx, true);
        let Some(closure) = status.closure().filter(|c| c.form == Form::SecondOrder) else {
            return (status, 0);
        };
        let centre: Vec<f64> = bx.iter().map(|b| b.mid()).collect();
        let mut shares = 0;
        for (level, outer) in ancestors.iter().enumerate() {
            self.load(outer);
            self.first_order_forms(bx, &centre);
            self.second_order_form(bx, &centre);
            if self.closed(Form::SecondOrder, bx, &centre).and_then(|s| s.closure()) != Some(closure) {
                break;
            }
            shares |= 1 << level;
        }
        (status, shares)
    }

    /// Bounds kept from another box, as if `bound_over` had computed them there.
    fn load(&mut self, b: &Bounds<N>) {
        self.hyper_out.clone_from(&b.hyper);
        self.hyper_bounded_over(&b.bx);
    }

    /// Close `bx` with the enclosures of `form`, from its centre's values and the
    /// derivative bounds held (`bound_over`'s, or the last evaluation's): `None` where they
    /// leave it undecided, or where those bounds are not of `form` over a box containing
    /// `bx`.
    pub fn close_within(&mut self, bx: &[Interval], form: Form) -> Option<BoxStatus> {
        if self.bounded != Some(form) || !box_inside(bx, &self.bounded_over) {
            return None;
        }
        let centre: Vec<f64> = bx.iter().map(|b| b.mid()).collect();
        self.forms_from_bounds(bx, &centre, form);
        self.closed(form, bx, &centre)
    }

    /// The enclosures of `form` over `bx` into `enclosures`, from the derivative bounds in
    /// `dual_out` (and `hyper_out`) over a box containing `bx`: the first-order forms,
    /// intersected with the second-order one for `SecondOrder` where the tape is twice
    /// differentiable.
    fn forms_from_bounds(&mut self, bx: &[Interval], centre: &[f64], form: Form) {
        if self.takes_hessians(form) {
            self.centre_duals(centre);
        } else {
            self.centre_values(centre);
        }
        self.forms_at_evaluated_centre(bx, centre, form);
    }

    /// `forms_from_bounds` once `centre` is evaluated as `form` needs (h(c), and ∇h(c) for
    /// the second-order form).
    fn forms_at_evaluated_centre(&mut self, bx: &[Interval], centre: &[f64], form: Form) {
        self.first_order_forms(bx, centre);
        if self.takes_hessians(form) {
            self.second_order_form(bx, centre);
        }
    }

    /// Whether the enclosures of `form` include the second-order one on this tape.
    fn takes_hessians(&self, form: Form) -> bool {
        form == Form::SecondOrder && self.second_order
    }

    /// Whether to try the first-order forms alone before the second-order one: while they
    /// close at least one box in eight (or too few boxes were seen to tell), and on every
    /// 32nd box to keep the estimate current. Either way a box gets the same enclosures, and
    /// both paths test the first-order ones before adding the second-order form, so neither
    /// the proof nor its hints depend on this choice (which depends on the thread count).
    fn first_order_pays(&self) -> bool {
        self.first_order_tries < 64
            || 8 * self.first_order_closes >= self.first_order_tries
            || self.judged.is_multiple_of(32)
    }

    /// h and its interval Jacobian over `bx` (`Dual<Interval>`) into `dual_out`, each
    /// operation's value narrowed by its mean-value form (`centred`); h(c) at `centre`, the
    /// middle of `bx`, into `point_out` (`centre_values`), which that form needs.
    fn eval_duals(&mut self, bx: &[Interval], centre: &[f64]) {
        self.centre_values(centre);
        let duals: Vec<Dual<Interval, N>> =
            bx.iter().enumerate().map(|(i, &b)| Dual::variable(b, i, bx.len())).collect();
        let (narrowed, at_centre) = (&self.narrowed, self.iv_regs.values());
        self.tape.eval_adjusted(&duals, &mut self.dual_regs, &mut self.dual_out, |i, mut d| {
            if narrowed[i] {
                d.v = centred(d.v, &d.d, at_centre[i], bx, centre);
            }
            d
        });
        self.mark_bounded(Form::FirstOrder, bx);
    }

    fn mark_bounded(&mut self, form: Form, bx: &[Interval]) {
        self.bounded = Some(form);
        self.bounded_over.clear();
        self.bounded_over.extend_from_slice(bx);
    }

    /// `hyper_out` holds the bounds over `bx`: their first-order parts into `dual_out`.
    fn hyper_bounded_over(&mut self, bx: &[Interval]) {
        for (d, h) in self.dual_out.iter_mut().zip(&self.hyper_out) {
            *d = h.first_order();
        }
        self.mark_bounded(Form::SecondOrder, bx);
    }

    /// h, its Jacobian and its Hessian over `bx` (`Dual2<Interval>`) into `hyper_out`, and
    /// their first-order parts — bit for bit what `eval_duals` computes, since `Dual2`'s
    /// value and gradient follow `Dual`'s operations — into `dual_out`; h(c) and ∇h(c) at
    /// `centre`, the middle of `bx`, into `at_centre` (`centre_duals`), by whose values it
    /// narrows.
    fn eval_hyper(&mut self, bx: &[Interval], centre: &[f64]) {
        let n = bx.len();
        self.centre_duals(centre);
        let over_box: Vec<Dual2<Interval, N>> = (0..n).map(|i| Dual2::variable(bx[i], i, n)).collect();
        let (narrowed, at_centre) = (&self.narrowed, self.centre_dual_regs.values());
        // The centre duals' values are `centre_values`' bit for bit and the value and
        // gradient parts here are `eval_duals`', so the values are narrowed alike.
        self.tape.eval_adjusted(&over_box, &mut self.hyper_regs, &mut self.hyper_out, |i, mut h| {
            if narrowed[i] {
                h.v = centred(h.v, &h.g, at_centre[i].v, bx, centre);
            }
            h
        });
        self.hyper_bounded_over(bx);
    }

    /// h(c) by interval evaluation at the centre, into `point_out`; every operation's value
    /// there stays in `iv_regs`, for `eval_duals`.
    fn centre_values(&mut self, centre: &[f64]) {
        let point: Vec<Interval> = centre.iter().map(|&c| Interval::point(c)).collect();
        self.tape.eval(&point, &mut self.iv_regs, &mut self.point_out);
    }

    /// h(c) and ∇h(c) by a first-order dual evaluation at the centre, into `at_centre`, and
    /// h(c) into `point_out` too: the dual's value part is bit for bit `centre_values`'s,
    /// so the second-order path need not evaluate the centre twice.
    fn centre_duals(&mut self, centre: &[f64]) {
        let n = centre.len();
        let point: Vec<Dual<Interval, N>> =
            centre.iter().enumerate().map(|(i, &c)| Dual::variable(Interval::point(c), i, n)).collect();
        self.tape.eval(&point, &mut self.centre_dual_regs, &mut self.at_centre);
        for (p, d) in self.point_out.iter_mut().zip(&self.at_centre) {
            *p = d.v;
        }
    }

    /// h(c) + Σ J_i (B_i − c_i) for every atom from `dual_out` and `point_out` (h(c)),
    /// intersected with the natural enclosure (the dual's value part) unless the mode is
    /// pure mean-value.
    fn first_order_forms(&mut self, bx: &[Interval], centre: &[f64]) {
        for (j, e) in self.enclosures.iter_mut().enumerate() {
            *e = first_order_form(self.mode, self.point_out[j], &self.dual_out[j], bx, centre);
        }
    }

    /// The second-order Taylor form from `hyper_out` (the Hessian enclosure over the box)
    /// and `at_centre` (h(c), ∇h(c)), intersected with the enclosures `first_order_forms`
    /// left for the same box.
    fn second_order_form(&mut self, bx: &[Interval], centre: &[f64]) {
        let delta = offsets(bx, centre);
        for (j, e) in self.enclosures.iter_mut().enumerate() {
            let t = taylor_form(&self.at_centre[j], &self.hyper_out[j], &delta);
            *e = t.intersect(*e).unwrap_or(t);
        }
    }

    /// Closed, by the enclosures of `form` over `bx`, if some premise atom is impossible or
    /// every conclusion holds, on the whole box or where the premise holds.
    fn closed(&self, form: Form, bx: &[Interval], centre: &[f64]) -> Option<BoxStatus> {
        let np = self.n_premise;
        let atoms = self.atoms;
        if (0..np).any(|j| relation(&atoms[j], self.enclosures[j]) == Relation::Outside) {
            // (An atom below its lower bound is one of the outside ones.)
            let above = !(0..np).any(|j| below_lower_bound(&atoms[j], self.enclosures[j]));
            return Some(BoxStatus::PremiseInfeasible { above, form });
        }
        if !self.concludes {
            return None;
        }
        if self.cond.concludes(|i| self.relation_of(np + i) == Relation::Inside) {
            return Some(BoxStatus::Proved { form, relies: Relies::Nothing });
        }
        let relies = self.proved_where_premise_holds(form, bx, centre)?;
        Some(BoxStatus::Proved { form, relies })
    }

    /// Whether every conclusion holds where the premise does, each side of a conclusion
    /// atom that its enclosure leaves open by multipliers on the open sides of the premise
    /// atoms (`proves_within`); if so, on which bounds of the premise the proof relies.
    /// This closes a box that straddles the premise's boundary where a conclusion fails
    /// only beyond it, which the enclosures of each atom alone leave to ever smaller boxes
    /// along that boundary. It needs the derivatives, so not in natural mode.
    fn proved_where_premise_holds(&self, form: Form, bx: &[Interval], centre: &[f64]) -> Option<Relies> {
        let np = self.n_premise;
        if self.mode == Enclosure::Natural || np == 0 {
            return None;
        }
        let premise: Vec<Side> = (0..np).flat_map(|k| open_sides(&self.atoms[k], k, self.enclosures[k])).collect();
        if premise.is_empty() {
            // The premise holds on the whole box: nothing to condition on.
            return None;
        }
        let upper_used = std::cell::Cell::new(false);
        let holds = |i: usize| {
            let j = np + i;
            open_sides(&self.atoms[j], j, self.enclosures[j]).all(|r| {
                let upper = self.proves_within(r, &premise, form, bx, centre);
                upper.inspect(|&u| upper_used.set(upper_used.get() || u)).is_some()
            })
        };
        self.cond.concludes(holds).then(|| if upper_used.get() { Relies::AnUpperBound } else { Relies::LowerBounds })
    }

    /// Whether r < 0 (≤ 0 if not strict) on `bx` wherever every q_k of `premise` is ≤ 0: by
    /// r − Σ λ_k q_k < 0 on all of `bx` for multipliers λ_k ≥ 0, since each λ_k q_k ≤ 0
    /// there. The enclosures of that combination are those of `form` (the derivatives of a
    /// linear combination are the same combination of the atoms' derivatives, whose
    /// enclosures are at hand); the λ_k are `multipliers`'. If so, whether a side with a
    /// positive multiplier is an upper bound.
    fn proves_within(&self, r: Side, premise: &[Side], form: Form, bx: &[Interval], centre: &[f64]) -> Option<bool> {
        let lambdas = self.multipliers(r, premise, bx)?;
        let at_centre = combination(r, premise, &lambdas, |j| self.point_out[j]);
        let over_box = combination(r, premise, &lambdas, |j| self.dual_out[j]);
        let mut e = first_order_form(self.mode, at_centre, &over_box, bx, centre);
        if self.takes_hessians(form) {
            let at_centre = combination(r, premise, &lambdas, |j| self.at_centre[j]);
            let over_box = combination(r, premise, &lambdas, |j| self.hyper_out[j]);
            let t = taylor_form(&at_centre, &over_box, &offsets(bx, centre));
            e = t.intersect(e).unwrap_or(t);
        }
        let proved = if r.strict { e.hi < 0.0 } else { e.hi <= 0.0 };
        proved.then(|| premise.iter().zip(&lambdas).any(|(q, &l)| q.upper && l > 0.0))
    }

    /// Multipliers λ_k ≥ 0 that lower an estimate of the upper bound of r − Σ λ_k q_k over
    /// `bx`, from the midpoints and radii of the centre values and of the gradients'
    /// enclosures: U(λ) = r(c) − Σ λ_k q_k(c) + Σ_i ρ_i (|ṙ_i − Σ λ_k q̇_ki| + rad ṙ_i +
    /// Σ λ_k rad q̇_ki), ρ the box's radii. U is convex and piecewise linear in each λ_k, so
    /// its least value over one λ_k ≥ 0, the others fixed, lies at 0 or at a kink; two
    /// rounds over the sides, each λ_k in turn. `None` where that does not lower U below
    /// U(0) (the bound of r alone, already tried).
    fn multipliers(&self, r: Side, premise: &[Side], bx: &[Interval]) -> Option<Vec<f64>> {
        let n = bx.len();
        let value = |s: Side| s.of(self.point_out[s.atom]).mid();
        let slopes = |s: Side| -> Vec<(f64, f64)> {
            let d = &self.dual_out[s.atom].d;
            (0..n).map(|i| s.signed(d[i])).map(|d| (d.mid(), 0.5 * d.width())).collect()
        };
        let (r0, dr) = (value(r), slopes(r));
        let (q0, dq): (Vec<f64>, Vec<Vec<(f64, f64)>>) = premise.iter().map(|&q| (value(q), slopes(q))).unzip();
        let estimate = |lambdas: &[f64]| {
            let at_centre = r0 - lambdas.iter().zip(&q0).map(|(l, q)| l * q).sum::<f64>();
            (0..n).fold(at_centre, |acc, i| {
                let mid = dr[i].0 - lambdas.iter().zip(&dq).map(|(l, q)| l * q[i].0).sum::<f64>();
                let rad = dr[i].1 + lambdas.iter().zip(&dq).map(|(l, q)| l * q[i].1).sum::<f64>();
                acc + 0.5 * bx[i].width() * (mid.abs() + rad)
            })
        };
        let mut lambdas = vec![0.0; premise.len()];
        let unconditioned = estimate(&lambdas);
        let mut best = unconditioned;
        for _ in 0..2 {
            for k in 0..premise.len() {
                // The kinks in λ_k: where the i-th slope of the rest of the combination vanishes.
                let rest = |i: usize| {
                    dr[i].0 - (0..premise.len()).filter(|&m| m != k).map(|m| lambdas[m] * dq[m][i].0).sum::<f64>()
                };
                let kinks: Vec<f64> =
                    (0..n).map(|i| rest(i) / dq[k][i].0).filter(|l| l.is_finite() && *l > 0.0).collect();
                for l in kinks.into_iter().chain([0.0]) {
                    let mut trial = lambdas.clone();
                    trial[k] = l;
                    let u = estimate(&trial);
                    if u < best {
                        (best, lambdas) = (u, trial);
                    }
                }
            }
        }
        (best < unconditioned).then_some(lambdas)
    }

    /// How atom `j`'s enclosure relates to its bounds.
    fn relation_of(&self, j: usize) -> Relation {
        relation(&self.atoms[j], self.enclosures[j])
    }

    /// Where `bx` touches the boundary of the domain: its centre moved onto each face it
    /// touches, and onto all of them at once. A strict conclusion such as g(x) < 1 can fail
    /// only on a face (x3 = 1 for g = x3², with X_v = [−1, 1] in x3), which box centres never
    /// reach: without these points such a false claim is never refuted and the search grows
    /// until a limit ends it.
    fn boundary_points(&self, bx: &[Interval], centre: &[f64]) -> Vec<Vec<f64>> {
        let mut points = Vec::new();
        let mut corner = centre.to_vec();
        for (i, (b, [lo, hi])) in bx.iter().zip(&self.cond.spec.domain).enumerate() {
            for bound in [*lo, *hi] {
                if (b.lo == bound || b.hi == bound) && lo < hi {
                    let mut p = centre.to_vec();
                    p[i] = bound;
                    corner[i] = bound;
                    points.push(p);
                }
            }
        }
        if points.len() > 1 {
            points.push(corner);
        }
        points
    }

    /// The atoms not yet decided on the box: the premise's not known to hold, and those of
    /// each conclusion that holds neither on its own atom nor on its alternative's.
    fn undecided(&self) -> Vec<usize> {
        let np = self.n_premise;
        let open = |j: usize| self.relation_of(j) != Relation::Inside;
        let mut undecided: Vec<usize> = (0..np).filter(|&j| open(j)).collect();
        if self.concludes {
            for (i, alt) in self.cond.alternatives().iter().enumerate() {
                let (own, alt) = (np + i, alt.map(|a| np + a));
                if open(own) && alt.is_none_or(open) {
                    undecided.push(own);
                    undecided.extend(alt);
                }
            }
        }
        undecided
    }

    /// Of the `undecided` atoms, those that can still close the boxes around the centre
    /// (`point_out`), whose split should follow them. Where a conclusion fails at the centre
    /// only the premise can close them, by the premise atoms that fail there; where the
    /// premise holds at the centre only the conclusions can. Otherwise all of them.
    fn closable_around_centre(&self, undecided: Vec<usize>) -> Vec<usize> {
        let np = self.n_premise;
        let at_centre = |j: usize| relation(&self.atoms[j], self.point_out[j]);
        let premise_holds = (0..np).all(|j| at_centre(j) == Relation::Inside);
        let conclusion_fails =
            self.concludes && self.cond.some_conclusion_fails(|i| at_centre(np + i) == Relation::Outside);
        let keep = |j: &usize| {
            if conclusion_fails && !premise_holds {
                *j < np && at_centre(*j) == Relation::Outside
            } else if premise_holds {
                *j >= np
            } else {
                true
            }
        };
        let closable: Vec<usize> = undecided.iter().copied().filter(keep).collect();
        if closable.is_empty() {
            undecided
        } else {
            closable
        }
    }

    /// Whether `point` is a counterexample: a quick f64 screen, then the full check.
    pub fn refutes(&mut self, point: &[f64]) -> bool {
        let tape = self.tape;
        tape.eval(point, &mut self.f64_regs, &mut self.f64_out);
        let np = self.n_premise;
        let atoms = &self.atoms;
        let candidate = (0..np).all(|j| holds_f64(&atoms[j], self.f64_out[j]))
            && self.cond.some_conclusion_fails(|i| !holds_f64(&atoms[np + i], self.f64_out[np + i]));
        if !candidate {
            return false;
        }
        let iv: Vec<Interval> = point.iter().map(|&c| Interval::point(c)).collect();
        tape.eval(&iv, &mut self.iv_regs, &mut self.point_out);
        self.violated_at_centre(point)
    }

    /// At the centre: the premise holds and some conclusion fails, both by the interval
    /// evaluation at the point (`point_out`) and by plain f64 evaluation.
    fn violated_at_centre(&mut self, centre: &[f64]) -> bool {
        let np = self.n_premise;
        let atoms = &self.atoms;
        let premise = (0..np).all(|j| relation(&atoms[j], self.point_out[j]) == Relation::Inside);
        let fails =
            self.cond.some_conclusion_fails(|i| relation(&atoms[np + i], self.point_out[np + i]) == Relation::Outside);
        if !(premise && fails) {
            return false;
        }
        self.tape.eval(centre, &mut self.f64_regs, &mut self.f64_out);
        let premise_f64 = (0..np).all(|j| holds_f64(&atoms[j], self.f64_out[j]));
        let fails_f64 = self.cond.some_conclusion_fails(|i| !holds_f64(&atoms[np + i], self.f64_out[np + i]));
        premise_f64 && fails_f64
    }

    /// The dimension with the largest width × sensitivity of the undecided atoms (widest
    /// relative width without gradients). `None` when nothing is wide enough to split.
    fn split_dimension(&self, bx: &[Interval], gradients: bool) -> Option<usize> {
        let domain = &self.cond.spec.domain;
        let undecided = self.closable_around_centre(self.undecided());
        // Score: (width × slope of the undecided atoms, relative width), compared in order.
        let mut best: Option<(usize, (f64, f64))> = None;
        for (i, b) in bx.iter().enumerate() {
            let full = domain[i][1] - domain[i][0];
            let w = b.hi - b.lo;
            if !(w > MIN_RELATIVE_WIDTH * full) {
                continue;
            }
            let slope: f64 =
                if gradients { undecided.iter().map(|&j| magnitude(self.dual_out[j].d[i])).sum() } else { 0.0 };
            let sensitivity = if (w * slope).is_nan() { f64::INFINITY } else { w * slope };
            let score = (sensitivity, w / full);
            if best.is_none_or(|(_, s)| score > s) {
                best = Some((i, score));
            }
        }
        best.map(|(i, _)| i)
    }
}

/// Whether `bx` lies inside `outer` (of the same dimension) in every variable.
fn box_inside(bx: &[Interval], outer: &[Interval]) -> bool {
    bx.len() == outer.len() && bx.iter().zip(outer).all(|(b, o)| b.is_subset_of(*o))
}

/// One side of an atom as a constraint s ≤ 0 (< 0 where `strict`): the atom's value minus
/// its upper bound, or its lower bound minus the value.
#[derive(Clone, Copy, Debug)]
struct Side {
    atom: usize,
    upper: bool,
    bound: f64,
    strict: bool,
}

impl Side {
    /// s from the atom's value, in any sound arithmetic.
    fn of<T: Scalar>(self, value: T) -> T {
        self.signed(value - T::from_f64(self.bound))
    }

    /// `x` with the side's sign: as it is for an upper bound, negated for a lower one (so
    /// ∂s from the atom's derivative).
    fn signed<T: Scalar>(self, x: T) -> T {
        if self.upper {
            x
        } else {
            -x
        }
    }
}

/// r − Σ λ_k q_k over the sides of `premise` with a positive λ_k, from each atom's value
/// (with its derivatives, in any sound arithmetic).
fn combination<T: Scalar>(r: Side, premise: &[Side], lambdas: &[f64], value: impl Fn(usize) -> T) -> T {
    let weighted = premise.iter().zip(lambdas).filter(|(_, &l)| l > 0.0);
    weighted.fold(r.of(value(r.atom)), |acc, (q, &l)| acc - q.of(value(q.atom)).scale(l))
}

/// The sides of atom `j` that its enclosure `e` does not show to hold on the whole box.
fn open_sides(a: &Atom, j: usize, e: Interval) -> impl Iterator<Item = Side> {
    let side = |upper, bound| Side { atom: j, upper, bound, strict: a.strict };
    let upper = a.hi.filter(|&hi| !upper_bound_holds(a, e, hi)).map(|hi| side(true, hi));
    let lower = a.lo.filter(|&lo| !lower_bound_holds(a, e, lo)).map(|lo| side(false, lo));
    upper.into_iter().chain(lower)
}

/// The first-order enclosure of a function over `bx` from its value at the centre and its
/// value and gradient enclosures over the box: the mean-value form, intersected with the
/// natural extension (the dual's value part) unless the mode is pure mean-value.
fn first_order_form<const N: usize>(
    mode: Enclosure,
    at_centre: Interval,
    over_box: &Dual<Interval, N>,
    bx: &[Interval],
    centre: &[f64],
) -> Interval {
    let mv = mean_value_form(at_centre, &over_box.d[..bx.len()], bx, centre);
    match mode {
        Enclosure::MeanValue => mv,
        _ => mv.intersect(over_box.v).unwrap_or(mv),
    }
}

/// δ = B − c per variable.
fn offsets(bx: &[Interval], centre: &[f64]) -> Vec<Interval> {
    bx.iter().zip(centre).map(|(&b, &c)| b - Interval::point(c)).collect()
}

/// The second-order Taylor form h(c) + ∇h(c)·δ + ½ δᵀ H(B) δ, from h(c) and ∇h(c) (a point
/// dual) and the Hessian's enclosure over the box.
fn taylor_form<const N: usize>(
    at_centre: &Dual<Interval, N>,
    over_box: &Dual2<Interval, N>,
    delta: &[Interval],
) -> Interval {
    let n = delta.len();
    // ½ δᵀ H δ: the diagonal as ½ H_kk δ_k² (δ_k² ≥ 0), each off-diagonal pair once.
    let mut t = (0..n).fold(at_centre.v, |acc, k| acc + at_centre.d[k] * delta[k]);
    for k in 0..n {
        t = t + over_box.hessian(k, k).scale(0.5) * delta[k].powi(2);
        for i in 0..k {
            t = t + over_box.hessian(k, i) * (delta[k] * delta[i]);
        }
    }
    t
}

/// An operation's natural enclosure over `bx`, narrowed by its mean-value form from its
/// value at the centre and its slopes over the box: what the tape's later
/// operations then read, over boxes that the duals are evaluated on. Through a network's
/// layers the natural extension widens by the sum of the weights' magnitudes times each
/// input's width; the mean-value form by the layer's slopes, in which the weights of
/// opposite signs cancel. A value that may be undefined (ENTIRE) stays so.
fn centred(natural: Interval, slopes: &[Interval], at_centre: Interval, bx: &[Interval], centre: &[f64]) -> Interval {
    if natural.may_be_undefined() {
        return natural;
    }
    let mv = mean_value_form(at_centre, slopes, bx, centre);
    mv.intersect(natural).unwrap_or(natural)
}

/// h(c) + Σ_i slope_i · (B_i − c_i): encloses h on `bx` when every slope encloses ∂h/∂x_i
/// there (the mean-value theorem; Clarke's for the Lipschitz kinks of abs, min and max).
fn mean_value_form(value: Interval, slopes: &[Interval], bx: &[Interval], centre: &[f64]) -> Interval {
    slopes.iter().zip(bx).zip(centre).fold(value, |acc, ((&s, &b), &c)| acc + s * (b - Interval::point(c)))
}

fn magnitude(i: Interval) -> f64 {
    i.lo.abs().max(i.hi.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verify::{ConditionSpec, Functions};

    /// The shortcut straight to the second-order evaluation relies on its value part being
    /// bit for bit the first-order evaluation, so that a proof does not depend on which
    /// path a box took.
    #[test]
    fn second_order_value_parts_are_the_first_order_evaluation() {
        let spec = ConditionSpec {
            name: "t".into(),
            variables: vec!["x".into(), "y".into(), "w".into()],
            domain: vec![[-1.0, 1.0], [-1.0, 1.0], [0.2, 0.6]],
            premise: vec![Atom::at_most("x^2 + 0.3*y^2", 0.8, false)],
            conclusion: vec![
                Atom::at_most("tanh(0.7*x - 1.3*y + 0.1) * sin(w*x) / (1 + w^2) - exp(0.2*y)", 0.5, true),
                Atom::at_most("(x + 0.2*y)^3 - sqrt(w + x^2)", 0.1, true),
            ],
        };
        let cond = Condition::compile(spec, &Functions::default()).unwrap();
        let mut ev = Evaluator::<3>::new(&cond, Enclosure::SecondOrder);
        for k in 0..200 {
            let t = k as f64 / 200.0;
            let bx = [
                Interval::new(-1.0 + t, -0.9 + 1.5 * t),
                Interval::new(0.3 - t, 0.35 - 0.5 * t),
                Interval::new(0.2 + 0.1 * t, 0.25 + 0.3 * t),
            ];
            let centre: Vec<f64> = bx.iter().map(|b| b.mid()).collect();
            ev.eval_duals(&bx, &centre);
            let first: Vec<Dual<Interval, 3>> = ev.dual_out.clone();
            ev.eval_hyper(&bx, &centre);
            for (a, b) in first.iter().zip(&ev.dual_out) {
                assert_eq!(a.v, b.v);
                assert_eq!(a.d, b.d);
            }
        }
    }

    /// A value that a nonlinear operation reads is narrowed by its own mean-value form first
    /// (`centred`): over x ∈ [0.4, 0.6], 4x − 4x² is [0.16, 1.76] by its natural extension but
    /// within [0.92, 1.08] by its mean-value form, so tanh of it takes slopes from the narrow
    /// interval, and the first-order enclosure's width is about 0.07 where the natural value's
    /// slopes would give about 0.16. It still holds every value.
    #[test]
    fn values_read_by_a_nonlinear_operation_are_narrowed_by_their_mean_value_form() {
        let spec = ConditionSpec {
            name: "t".into(),
            variables: vec!["x".into()],
            domain: vec![[0.4, 0.6]],
            premise: vec![],
            conclusion: vec![Atom::at_most("tanh(4*x - 4*x^2)", 0.0, false)],
        };
        let cond = Condition::compile(spec, &Functions::default()).unwrap();
        let e = Evaluator::<1>::new(&cond, Enclosure::Both).enclose(&[Interval::new(0.4, 0.6)])[0];
        assert!(e.hi - e.lo < 0.08, "{e:?}");
        for k in 0..=200 {
            let x = 0.4 + 0.001 * k as f64;
            assert!(e.contains((4.0 * x - 4.0 * x * x).tanh()), "{e:?} at {x}");
        }
    }

    fn condition(premise: Vec<Atom>, conclusion: Atom) -> Condition {
        let spec = ConditionSpec {
            name: "t".into(),
            variables: vec!["x".into(), "y".into()],
            domain: vec![[-1.0, 1.0], [-1.0, 1.0]],
            premise,
            conclusion: vec![conclusion],
        };
        Condition::compile(spec, &Functions::default()).unwrap()
    }

    fn judged(premise: Vec<Atom>, conclusion: Atom, bx: &[Interval]) -> BoxStatus {
        let cond = condition(premise, conclusion);
        Evaluator::<2>::new(&cond, Enclosure::SecondOrder).judge(bx, false)
    }

    /// A box across the premise's boundary, where the conclusion fails only beyond it,
    /// closes whole by a multiplier on the premise bound it relies on; where the conclusion
    /// fails within the premise too, it does not close.
    #[test]
    fn a_conclusion_that_fails_only_beyond_the_premise_closes_the_box() {
        let bx = [Interval::new(0.0, 1.0), Interval::new(-0.5, 0.5)];
        let conclusion = |bound| Atom::at_most("x + 0.1*y^2 + 0.02*x*y", bound, true);
        for (premise, relies) in [
            (Atom::at_most("x + 0.1*y^2", 0.5, false), Relies::AnUpperBound),
            (Atom { lo: Some(-0.5), hi: None, ..Atom::at_most("-x - 0.1*y^2", 0.0, false) }, Relies::LowerBounds),
        ] {
            let status = judged(vec![premise.clone()], conclusion(0.58), &bx);
            assert!(matches!(status, BoxStatus::Proved { relies: r, .. } if r == relies), "{status:?}");
            assert_eq!(judged(vec![premise], conclusion(0.45), &bx), BoxStatus::Stuck);
        }
    }

    /// At a corner of the premise, a conclusion that fails only beyond both of its bounds
    /// needs a multiplier on each: the box closes all the same.
    #[test]
    fn a_box_at_a_corner_of_the_premise_closes_by_both_bounds() {
        let bx = [Interval::new(0.0, 1.0), Interval::new(0.0, 1.0)];
        let premise = || vec![Atom::at_most("x", 0.5, false), Atom::at_most("y", 0.5, false)];
        let status = judged(premise(), Atom::at_most("x + y + 0.01*x*y", 1.05, true), &bx);
        assert!(matches!(status, BoxStatus::Proved { relies: Relies::AnUpperBound, .. }), "{status:?}");
        assert_eq!(judged(premise(), Atom::at_most("x + y", 0.95, true), &bx), BoxStatus::Stuck);
    }

    proptest::proptest! {
        /// Wherever a box closes by its premise's bounds (`Part::Whole`), no sampled point
        /// of it satisfies the premise and violates the conclusion.
        #[test]
        fn a_box_closed_within_its_premise_has_no_counterexample(
            a in proptest::array::uniform6(-2.0f64..2.0),
            b in proptest::array::uniform6(-2.0f64..2.0),
            c in proptest::array::uniform6(-2.0f64..2.0),
            levels in proptest::array::uniform3(-0.5f64..0.5),
            corner in proptest::array::uniform2(-1.0f64..0.5),
            width in 0.05f64..0.5,
        ) {
            let quadratic = |c: [f64; 6]| {
                format!("{} + {}*x + {}*y + {}*x^2 + {}*x*y + {}*tanh(x - y)", c[0], c[1], c[2], c[3], c[4], c[5])
            };
            let below = Atom::at_most(quadratic(a), levels[0], false);
            let above = Atom { lo: Some(levels[1]), hi: None, ..Atom::at_most(quadratic(c), 0.0, false) };
            let cond = condition(vec![below, above], Atom::at_most(quadratic(b), levels[2], true));
            let bx = [Interval::new(corner[0], corner[0] + width), Interval::new(corner[1], corner[1] + width)];
            let mut ev = Evaluator::<2>::new(&cond, Enclosure::SecondOrder);
            if ev.judge(&bx, false).closure().is_some_and(|c| c.by == Part::Whole) {
                for i in 0..=20 {
                    for k in 0..=20 {
                        let p = [bx[0].lo + width * i as f64 / 20.0, bx[1].lo + width * k as f64 / 20.0];
                        let v = cond.values_at(&p);
                        let premise = v[0] <= levels[0] && levels[1] <= v[1];
                        proptest::prop_assert!(!premise || v[2] < levels[2], "{p:?}: {v:?}");
                    }
                }
            }
        }
    }

    /// Bounds over an enclosing box close only boxes inside it, only for the form they were
    /// taken for, and only until another evaluation overwrites them.
    #[test]
    fn bounds_over_a_box_close_only_boxes_inside_it() {
        let spec = ConditionSpec {
            name: "t".into(),
            variables: vec!["x".into(), "y".into()],
            domain: vec![[-1.0, 1.0], [-1.0, 1.0]],
            premise: vec![],
            conclusion: vec![Atom::at_most("x^2 + y^2 + 0.1*x*y", 2.5, false)],
        };
        let cond = Condition::compile(spec, &Functions::default()).unwrap();
        let mut ev = Evaluator::<2>::new(&cond, Enclosure::SecondOrder);
        let outer = [Interval::new(0.0, 1.0), Interval::new(0.0, 1.0)];
        let (left, right) = crate::verify::search::split_box(&outer, 0);
        let beside = [Interval::new(0.5, 1.5), Interval::new(0.0, 1.0)];
        ev.bound_over(&outer, Form::SecondOrder);
        assert!(ev.close_within(&left, Form::SecondOrder).is_some());
        assert!(ev.close_within(&right, Form::SecondOrder).is_some());
        assert!(ev.close_within(&beside, Form::SecondOrder).is_none(), "a box reaching outside");
        assert!(ev.close_within(&left, Form::FirstOrder).is_none(), "another form");
        ev.judge(&beside, false);
        assert!(ev.close_within(&left, Form::SecondOrder).is_none(), "bounds overwritten");
    }
}
