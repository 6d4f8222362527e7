//! Bounded time-varying delay processes (DESIGN.md, "The network path"; Assumption 2's bound T-bar).
//!
//! A process is a function of the send time only: `delay_at(t)` is the delay of a message sent at
//! `t`. The random processes redraw every `hold_s`; the value in force at `t` is the draw of the
//! hold interval `k = floor(t / hold)` that contains it, taken from the counter-based stream `k`
//! of the link's seed, so it does not depend on which times were asked before, nor in what order.
//! Every value is integer nanoseconds and never exceeds the link's bound (checked at construction,
//! asserted in debug builds at every query).

use crate::NetemError;
use crate::draw_cache::{Answer, DrawCache};
use crate::stream::CounterStreams;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use teleswarm_config::{DelayProcess, DelayTrace, load_delay_trace};
use teleswarm_proto::SimTime;

/// One directed link's delay process, ready to be queried.
#[derive(Clone, Debug)]
pub struct DelayModel {
    kind: Kind,
    bound: SimTime,
}

#[derive(Clone, Debug)]
enum Kind {
    Constant(SimTime),
    /// The paper's `T = max * rand()` (section 5.2), on [min, max] in whole nanoseconds.
    Uniform {
        min: SimTime,
        max: SimTime,
        hold_ns: u64,
        streams: CounterStreams,
    },
    TruncatedNormal {
        law: TruncatedNormal,
        min: SimTime,
        max: SimTime,
        hold_ns: u64,
        streams: CounterStreams,
    },
    Trace(TraceReplay),
}

impl DelayModel {
    /// Builds the process of a link whose delays must stay within `bound_s` (T-bar), drawing from
    /// the streams of `seed` (normally `stream_seed(scenario_seed, "<src>-><dst>")`). A trace file
    /// is read here; an ill-formed process, or one that could exceed the bound, is an error.
    pub fn new(process: &DelayProcess, bound_s: f64, seed: u64) -> Result<Self, NetemError> {
        Self::build(process, bound_s, seed, &mut TraceCache::default())
    }

    /// A recorded trace already in memory, replayed piecewise constant (see [`DelayModel::delay_at`]).
    pub fn from_trace(trace: &DelayTrace, repeat: bool, bound_s: f64) -> Result<Self, NetemError> {
        let bound = bound_of(bound_s)?;
        let data = Arc::new(TraceData::new(trace)?);
        check_within("the trace's largest delay", data.max, bound)?;
        Ok(DelayModel { kind: Kind::Trace(TraceReplay { data, repeat }), bound })
    }

    pub(crate) fn build(
        process: &DelayProcess,
        bound_s: f64,
        seed: u64,
        traces: &mut TraceCache,
    ) -> Result<Self, NetemError> {
        let bound = bound_of(bound_s)?;
        let kind = match process {
            DelayProcess::Constant { value_s } => {
                let value = seconds("value_s", *value_s)?;
                check_within("value_s", value, bound)?;
                Kind::Constant(value)
            }
            DelayProcess::Uniform { min_s, max_s, hold_s } => {
                let (min, max) = range(*min_s, *max_s, bound)?;
                Kind::Uniform { min, max, hold_ns: hold_of(*hold_s)?, streams: CounterStreams::new(seed) }
            }
            DelayProcess::TruncatedNormal { mean_s, std_s, min_s, max_s, hold_s } => {
                let (min, max) = range(*min_s, *max_s, bound)?;
                if !mean_s.is_finite() {
                    return Err(NetemError::Delay(format!("mean_s must be finite (got {mean_s})")));
                }
                if !(std_s.is_finite() && *std_s > 0.0) {
                    return Err(NetemError::Delay(format!("std_s must be finite and > 0 (got {std_s})")));
                }
                let law = TruncatedNormal::new(*mean_s, *std_s, *min_s, *max_s);
                Kind::TruncatedNormal { law, min, max, hold_ns: hold_of(*hold_s)?, streams: CounterStreams::new(seed) }
            }
            DelayProcess::Trace { file, repeat } => {
                let data = traces.load(file)?;
                check_within(&format!("the largest delay of {}", file.display()), data.max, bound)?;
                Kind::Trace(TraceReplay { data, repeat: *repeat })
            }
        };
        Ok(DelayModel { kind, bound })
    }

    /// The delay of a message sent at `t`.
    pub fn delay_at(&self, t: SimTime) -> SimTime {
        let d = match &self.kind {
            Kind::Constant(v) => *v,
            Kind::Uniform { min, max, hold_ns, streams } => {
                let mut rng = streams.at(t.as_nanos() / hold_ns);
                SimTime::from_nanos(rng.random_range(min.as_nanos()..=max.as_nanos()))
            }
            Kind::TruncatedNormal { law, min, max, hold_ns, streams } => {
                let mut rng = streams.at(t.as_nanos() / hold_ns);
                // Rounding to whole nanoseconds is monotone, so the clamp only guards the f64 edge.
                SimTime::from_secs_f64(law.sample(&mut rng)).clamp(*min, *max)
            }
            Kind::Trace(replay) => replay.value_at(t),
        };
        debug_assert!(d <= self.bound, "delay {d} s above its bound {} s", self.bound);
        d
    }

    /// [`Self::delay_at`] through `cache`: a held random process draws each hold interval once
    /// per link, however many messages are sent in it and however often the lookahead asks it.
    /// The value in force is a function of the interval alone, so the cache changes no value.
    /// Draws of intervals before `t`'s are dropped: a link's messages are sent in time order.
    pub fn delay_at_cached(&self, t: SimTime, cache: &mut DrawCache) -> SimTime {
        match &self.kind {
            Kind::Uniform { hold_ns, .. } | Kind::TruncatedNormal { hold_ns, .. } => {
                let k = t.as_nanos() / hold_ns;
                cache.forget_before(k);
                cache.draw(k, || self.delay_at(t))
            }
            Kind::Constant(_) | Kind::Trace(_) => self.delay_at(t),
        }
    }

    /// The earliest delivery instant, on the physics grid of step `h`, of a message sent at a grid
    /// instant at or after `from` (itself on the grid), or `until` if none can be delivered before
    /// it. A message sent at t is delivered at `max(t + h, ceil_h(t + delay_at(t)))` (the relay's
    /// rule); the lookahead of the conductor's windows. `cache` keeps the draws of the random
    /// processes, one per hold interval, so each is drawn once per link however often it is asked.
    pub fn earliest_delivery(&self, from: SimTime, h: SimTime, until: SimTime, cache: &mut DrawCache) -> SimTime {
        let (from, h_ns) = (from.as_nanos(), h.as_nanos());
        let arrival = |t: u64, d: SimTime| t + h_ns.max(d.as_nanos().div_ceil(h_ns) * h_ns);
        let mut best = until.as_nanos();
        match &self.kind {
            Kind::Constant(v) => best = best.min(arrival(from, *v)),
            // Conservative: the smallest delay of the whole trace, from the first instant.
            Kind::Trace(replay) => best = best.min(arrival(from, replay.data.min)),
            Kind::Uniform { hold_ns, .. } | Kind::TruncatedNormal { hold_ns, .. } => {
                if let Some(known) = cache.recall(from, h_ns, best) {
                    return SimTime::from_nanos(known);
                }
                cache.forget_before(from / hold_ns);
                let mut k = from / hold_ns;
                let mut sent_at = None;
                loop {
                    // The first grid instant of hold interval k that is at or after `from`: the
                    // delay is the same over the interval, so it gives the interval's earliest arrival.
                    let t = from.max((k * hold_ns).div_ceil(h_ns) * h_ns);
                    if t + h_ns >= best {
                        break;
                    }
                    if t < (k + 1) * hold_ns {
                        let d = cache.draw(k, || self.delay_at(SimTime::from_nanos(t)));
                        if arrival(t, d) < best {
                            best = arrival(t, d);
                            sent_at = Some(t);
                        }
                    }
                    k += 1;
                }
                cache.remember(Answer { from, h: h_ns, until: until.as_nanos(), best, sent_at });
            }
        }
        SimTime::from_nanos(best)
    }

    /// T-bar: no value of [`DelayModel::delay_at`] exceeds it.
    pub fn bound(&self) -> SimTime {
        self.bound
    }

    /// How long a random draw stays in force; `None` for the constant and trace processes.
    pub fn hold(&self) -> Option<SimTime> {
        match &self.kind {
            Kind::Uniform { hold_ns, .. } | Kind::TruncatedNormal { hold_ns, .. } => {
                Some(SimTime::from_nanos(*hold_ns))
            }
            Kind::Constant(_) | Kind::Trace(_) => None,
        }
    }
}

fn seconds(what: &str, s: f64) -> Result<SimTime, NetemError> {
    if s.is_finite() && s >= 0.0 {
        Ok(SimTime::from_secs_f64(s))
    } else {
        Err(NetemError::Delay(format!("{what} must be finite and >= 0 (got {s})")))
    }
}

fn bound_of(bound_s: f64) -> Result<SimTime, NetemError> {
    seconds("delay_bound_s", bound_s)
}

fn check_within(what: &str, value: SimTime, bound: SimTime) -> Result<(), NetemError> {
    if value <= bound {
        Ok(())
    } else {
        Err(NetemError::Delay(format!("{what} = {value} s exceeds delay_bound_s = {bound} s")))
    }
}

fn range(min_s: f64, max_s: f64, bound: SimTime) -> Result<(SimTime, SimTime), NetemError> {
    let (min, max) = (seconds("min_s", min_s)?, seconds("max_s", max_s)?);
    if max_s < min_s {
        return Err(NetemError::Delay(format!("max_s = {max_s} must be >= min_s = {min_s}")));
    }
    check_within("max_s", max, bound)?;
    Ok((min, max))
}

fn hold_of(hold_s: f64) -> Result<u64, NetemError> {
    if hold_s.is_finite() && hold_s > 0.0 {
        // A hold shorter than half a nanosecond rounds to zero: redraw every nanosecond instead.
        Ok(SimTime::from_secs_f64(hold_s).as_nanos().max(1))
    } else {
        Err(NetemError::Delay(format!("hold_s must be finite and > 0 (got {hold_s})")))
    }
}

/// Normal(mean, std) conditioned on [lo, hi], in seconds.
#[derive(Clone, Debug)]
struct TruncatedNormal {
    normal: Normal<f64>,
    mean: f64,
    std: f64,
    lo: f64,
    hi: f64,
}

/// Rejections tried before sampling by inversion. Either way the value has exactly the truncated
/// law (an accepted draw is distributed as the conditioned normal whichever try accepts it, and so
/// is the inversion), so the cap only bounds the work when [lo, hi] holds little of the normal.
const MAX_REJECTIONS: usize = 64;

impl TruncatedNormal {
    fn new(mean: f64, std: f64, lo: f64, hi: f64) -> Self {
        let normal = Normal::new(mean, std).expect("std was checked finite and > 0");
        TruncatedNormal { normal, mean, std, lo, hi }
    }

    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        if self.lo == self.hi {
            return self.lo;
        }
        for _ in 0..MAX_REJECTIONS {
            let x = self.normal.sample(rng);
            if (self.lo..=self.hi).contains(&x) {
                return x;
            }
        }
        self.by_inversion(rng.random::<f64>())
    }

    /// The u-quantile of the truncated law, by bisection on the normal's CDF (or, in a tail, on the
    /// log of its survival function, which does not underflow however far the tail).
    fn by_inversion(&self, u: f64) -> f64 {
        const LIMIT: f64 = 1e150; // |z|^2 stays finite
        let a = ((self.lo - self.mean) / self.std).clamp(-LIMIT, LIMIT);
        let b = ((self.hi - self.mean) / self.std).clamp(-LIMIT, LIMIT);
        let z = if a >= 0.0 {
            upper_tail_quantile(a, b, u)
        } else if b <= 0.0 {
            -upper_tail_quantile(-b, -a, u)
        } else {
            let (pa, pb) = (normal_cdf(a), normal_cdf(b));
            let p = pa + u * (pb - pa);
            bisect(a, b, |z| normal_cdf(z) < p)
        };
        (self.mean + self.std * z).clamp(self.lo, self.hi)
    }
}

/// ln Q(z) for z >= 0, with Q the standard normal survival function: Q(z) = erfc(z / sqrt 2) / 2
/// and erfc from the Chebyshev fit of Numerical Recipes (`erfcc`, fractional error < 1.2e-7
/// everywhere), whose form t * exp(poly) gives the logarithm directly.
fn ln_normal_survival(z: f64) -> f64 {
    let x = z / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.5 * x);
    let poly = -1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98 + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    t.ln() - x * x + poly - std::f64::consts::LN_2
}

fn normal_cdf(z: f64) -> f64 {
    if z >= 0.0 { 1.0 - ln_normal_survival(z).exp() } else { ln_normal_survival(-z).exp() }
}

/// The u-quantile of the standard normal conditioned on [a, b], 0 <= a < b.
fn upper_tail_quantile(a: f64, b: f64, u: f64) -> f64 {
    let (la, lb) = (ln_normal_survival(a), ln_normal_survival(b));
    // Q(x) = Q(a) - u (Q(a) - Q(b)) = Q(a) (1 - u (1 - r)), r = Q(b) / Q(a).
    let r = (lb - la).exp();
    let target = la + (1.0 - u * (1.0 - r)).ln();
    bisect(a, b, |z| ln_normal_survival(z) > target)
}

/// The point of [lo, hi] where `below` (true left of it, false right of it) changes.
fn bisect(mut lo: f64, mut hi: f64, below: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if below(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A recorded trace in integer time, shared by every link that replays the same file.
#[derive(Debug)]
struct TraceData {
    times: Vec<u64>,
    delays: Vec<SimTime>,
    /// The end of the recorded span: the last sample holds as long as the spacing before it.
    end: u64,
    max: SimTime,
    min: SimTime,
}

impl TraceData {
    fn new(trace: &DelayTrace) -> Result<Self, NetemError> {
        if trace.times_s.is_empty() || trace.times_s.len() != trace.delays_s.len() {
            return Err(NetemError::Trace("a trace needs as many delays as times, and at least one".into()));
        }
        let mut times: Vec<u64> = Vec::with_capacity(trace.times_s.len());
        let mut delays: Vec<SimTime> = Vec::with_capacity(trace.times_s.len());
        for (&t_s, &d_s) in trace.times_s.iter().zip(&trace.delays_s) {
            let t = seconds("a trace time", t_s).map_err(|e| NetemError::Trace(e.to_string()))?.as_nanos();
            let d = seconds("a trace delay", d_s).map_err(|e| NetemError::Trace(e.to_string()))?;
            match times.last() {
                // Two times closer than a nanosecond: the later sample wins.
                Some(&last) if last == t => *delays.last_mut().expect("same length") = d,
                Some(&last) if last > t => {
                    return Err(NetemError::Trace(format!("times must be strictly increasing (at t_s = {t_s})")));
                }
                _ => {
                    times.push(t);
                    delays.push(d);
                }
            }
        }
        let n = times.len();
        let end = if n >= 2 { times[n - 1] + (times[n - 1] - times[n - 2]) } else { times[0] };
        let max = delays.iter().copied().max().expect("at least one sample");
        let min = delays.iter().copied().min().expect("at least one sample");
        Ok(TraceData { times, delays, end, max, min })
    }
}

#[derive(Clone, Debug)]
struct TraceReplay {
    data: Arc<TraceData>,
    repeat: bool,
}

impl TraceReplay {
    /// Piecewise constant: the sample at or before `t` (the first sample before the trace starts).
    /// Without repeat the last sample holds for ever; with repeat the span [first time, end) loops.
    fn value_at(&self, t: SimTime) -> SimTime {
        let d = &*self.data;
        let first = d.times[0];
        let mut tau = t.as_nanos();
        if self.repeat && tau >= d.end && d.end > first {
            tau = first + (tau - first) % (d.end - first);
        }
        let i = d.times.partition_point(|&x| x <= tau);
        d.delays[i.saturating_sub(1)]
    }
}

/// Trace files read once however many links replay them.
#[derive(Default)]
pub(crate) struct TraceCache(BTreeMap<PathBuf, Arc<TraceData>>);

impl std::fmt::Debug for TraceCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_set().entries(self.0.keys()).finish()
    }
}

impl TraceCache {
    fn load(&mut self, file: &std::path::Path) -> Result<Arc<TraceData>, NetemError> {
        if let Some(d) = self.0.get(file) {
            return Ok(d.clone());
        }
        let trace = load_delay_trace(file).map_err(NetemError::Trace)?;
        let data = Arc::new(TraceData::new(&trace)?);
        self.0.insert(file.to_path_buf(), data.clone());
        Ok(data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_matches_tabulated_values() {
        // Abramowitz & Stegun table 26.1.
        for (z, p) in [(0.0, 0.5), (1.0, 0.841_344_746), (-1.96, 0.024_997_895), (3.0, 0.998_650_102)] {
            assert!((normal_cdf(z) - p).abs() < 1e-7, "Phi({z}) = {} != {p}", normal_cdf(z));
        }
        // Far tail, in logs: ln Q(10) = ln(7.619853e-24).
        assert!((ln_normal_survival(10.0) - 7.619_853_024e-24_f64.ln()).abs() < 1e-6);
    }

    #[test]
    fn inversion_gives_the_truncated_quantiles() {
        // Symmetric truncation: the median is the mean, u = 0 and 1 give the ends.
        let law = TruncatedNormal::new(0.4, 0.2, 0.0, 0.8);
        assert!((law.by_inversion(0.5) - 0.4).abs() < 1e-6);
        assert!((law.by_inversion(0.0) - 0.0).abs() < 1e-6);
        assert!((law.by_inversion(1.0) - 0.8).abs() < 1e-6);
        // Entirely in the lower tail (mean far above the interval): mass piles at the top end.
        let far = TruncatedNormal::new(1.0, 0.01, 0.0, 0.1);
        let median = far.by_inversion(0.5);
        // Exponential tail of rate (mean - hi) / std^2 = 9000 / s: median ~ hi - ln 2 / 9000.
        assert!((median - (0.1 - std::f64::consts::LN_2 / 9000.0)).abs() < 2e-6, "median {median}");
    }
}
