//! Reading `--data` folders into segmented, labelled subjects.

use clap::Args;
use reachcast_datasets::{RecordingFormat, Session, open_with};
use reachcast_evaluation::Subject;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::grid::{CELL_ALONE, Lookback, grid_steps};
use reachcast_evaluation::movements::{part_at_rest, segmentation_for};
use reachcast_motion::evidence::{Accumulation, AtEnd};
use reachcast_motion::gmm::{DirectionParams, GmmParams};
pub use reachcast_publishers::source::BagArgs;

/// Which recordings of a `--data` folder to use.
#[derive(Debug, Args)]
pub struct DataArgs {
    /// A folder of session files (e.g. from `reachcast simulate`), of two-Myo CSV files or of
    /// rosbag2 `.mcap` files, or one `.mcap` file.
    #[arg(long)]
    pub data: std::path::PathBuf,
    /// Only this subject (default: every subject in the folder).
    #[arg(long)]
    pub subject: Option<String>,
    /// Only these session numbers, comma-separated (e.g. `0,1,2,3`; default: all).
    #[arg(long, value_delimiter = ',')]
    pub sessions: Vec<u32>,
    /// Only this part of every recording, `FROM:TO` as shares of its frames: `0:0.65` trains on the
    /// first 65 % of each and `0.65:1` tests on the rest, as a model meets the later part of a
    /// session (default: all of it).
    #[arg(long, value_parser = parse_part)]
    pub part: Option<(f64, f64)>,
    /// With `--part`: move each cut to the middle of the nearest rest between two movements of the
    /// recording's offline segmentation, so that no movement (a whole repetition, in a rosbag) is
    /// cut in two.
    #[arg(long, requires = "part")]
    pub cut_at_rest: bool,
    /// Only these classes, comma-separated names (e.g. `0,45,90,135,180` of the rosbags' nine):
    /// recordings of one other class are left out, trials of other classes unlabelled, and the
    /// classes renumbered in the order given (default: all).
    #[arg(long, value_delimiter = ',')]
    pub only_classes: Vec<String>,
    /// How rosbag2 files are read.
    #[command(flatten)]
    pub bag: BagArgs,
}

/// Reads `FROM:TO`, two shares in 0-1 with FROM < TO.
fn parse_part(text: &str) -> Result<(f64, f64), String> {
    let bad = || format!("'{text}' is not FROM:TO with 0 ≤ FROM < TO ≤ 1 (e.g. 0.65:1)");
    let (from, to) = text.split_once(':').ok_or_else(bad)?;
    let (from, to): (f64, f64) = (
        from.trim().parse().map_err(|_| bad())?,
        to.trim().parse().map_err(|_| bad())?,
    );
    if (0.0..1.0).contains(&from) && from < to && to <= 1.0 {
        Ok((from, to))
    } else {
        Err(bad())
    }
}

/// Reads a covariance regularisation: a finite number ≥ 0.
fn parse_reg_covar(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("'{text}' is not a finite number ≥ 0 (e.g. 1e-2)")),
    }
}

impl DataArgs {
    /// Opens, filters, segments and labels.
    pub fn subjects(&self) -> Result<Vec<Subject>, Box<dyn std::error::Error>> {
        let (format, sessions) = self.sessions()?;
        Ok(Subject::group(sessions, &segmentation_for(format))?)
    }

    /// Opens and filters: the chosen sessions (or parts of them) in subject and session order, and
    /// the format they were read from.
    pub fn sessions(&self) -> Result<(RecordingFormat, Vec<Session>), Box<dyn std::error::Error>> {
        let dataset = open_with(&self.data, &self.bag.topics())?;
        let (subject, sessions) = (self.subject.as_deref(), &self.sessions);
        let mut chosen: Vec<_> = dataset
            .sessions
            .into_iter()
            .filter(|s| subject.is_none_or(|name| s.subject == name))
            .filter(|s| sessions.is_empty() || sessions.contains(&s.session))
            .filter_map(|s| match self.only_classes.as_slice() {
                [] => Some(Ok(s)),
                keep => s
                    .with_classes(keep)
                    .map_err(|e| {
                        format!("{} session {}: --only-classes: {e}", s.subject, s.session)
                    })
                    .transpose(),
            })
            .map(|s| match (s, self.part) {
                (Ok(s), Some((from, to))) => self.part_of(&s, from, to, dataset.format),
                (s, _) => s,
            })
            .collect::<Result<_, _>>()?;
        if chosen.is_empty() {
            return Err(format!(
                "{}: no session matches (subject {}, sessions {:?})",
                self.data.display(),
                subject.unwrap_or("any"),
                sessions
            )
            .into());
        }
        chosen.sort_by(|a, b| (&a.subject, a.session).cmp(&(&b.subject, b.session)));
        Ok((dataset.format, chosen))
    }

    /// The part `from`-`to` of `session`, its cuts moved into rests with `--cut-at-rest`.
    fn part_of(
        &self,
        session: &Session,
        from: f64,
        to: f64,
        format: RecordingFormat,
    ) -> Result<Session, String> {
        let part = if self.cut_at_rest {
            part_at_rest(session, from, to, &segmentation_for(format)).map_err(|e| e.to_string())
        } else {
            session.part(from, to).map_err(|e| e.to_string())
        };
        part.map_err(|e| {
            format!(
                "{} session {}: --part {from}:{to}: {e}",
                session.subject, session.session
            )
        })
    }
}

/// What a fit takes where the command line is silent.
///
/// Recordings with a protocol (the paper's cued out-and-back, as the simulator and `record` make)
/// get the paper's settings, and `evaluate`, which compares with the paper, always does. `train`
/// gives recordings without one — continuous tasks such as the two-Myo files and the rosbags —
/// [`Defaults::CONTINUOUS`]: on the real two-Myo files the paper's settings choose a rule of
/// 71.0 % in 130 ms on blocked folds, these 90.3 % in 222 ms; trained on the first 65 % of each
/// file they decide 91.3 % of the later part's 46 movements right offline in 231 ms and command
/// 44 of them live, 87.0 % of their commands right, the first right one 239 ms after the onset
/// (README, "Training and evaluation").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Defaults {
    /// What the evidence adds up.
    pub evidence: Accumulation,
    /// What a movement that ends undecided gets.
    pub at_end: AtEnd,
    /// Cross-validated accuracy the thresholds must reach.
    pub confidence: f64,
    /// The mean time to decision the thresholds may take, ms.
    pub max_decision_ms: Option<f64>,
    /// Most Gaussian components per class.
    pub max_components: usize,
    /// k-means++ starts per GMM fit.
    pub gmm_starts: u16,
    /// Added to every GMM covariance's diagonal.
    pub reg_covar: f64,
    /// Where the live evidence starts.
    pub lookback: Lookback,
    /// The grid steps around a threshold pair whose mean accuracy it is chosen by.
    pub plateau: usize,
}

impl Defaults {
    /// The paper's procedure, with scikit-learn's GMM defaults.
    pub const PAPER: Self = Self {
        evidence: Accumulation::Posteriors,
        at_end: AtEnd::Nothing,
        confidence: 0.95,
        max_decision_ms: None,
        max_components: 3,
        gmm_starts: 1,
        reg_covar: 1e-6,
        lookback: Lookback::AT_ONSET,
        plateau: CELL_ALONE,
    };

    /// For recordings without a protocol: summed log posteriors, whose margin does not saturate
    /// as the paper's ratio does on posteriors near 0 or 1; the leading class for a short
    /// movement that ends undecided, which a continuous task has many of; a 250 ms budget, since
    /// a continuous task's next movement does not wait; live evidence from as long before the
    /// live onset as the detector's delay, so that the live rule counts from where its thresholds
    /// were chosen to and decides within the budget's time of the movement's start, not the
    /// budget after the detector's delay; regularised mixtures of up to 4 components and five
    /// starts, which keep a class's 28-dimensional mixture from wrapping its training frames;
    /// 90 %, which no rule on these files reaches at 95 %; thresholds chosen on the mean accuracy
    /// of their neighbours within one grid step, which on the later parts of the real files
    /// carries over where the best cell alone falls short by a movement.
    pub const CONTINUOUS: Self = Self {
        evidence: Accumulation::LogPosteriors,
        at_end: AtEnd::LeadingClass,
        confidence: 0.9,
        max_decision_ms: Some(250.0),
        max_components: 4,
        gmm_starts: 5,
        reg_covar: 1e-2,
        lookback: Lookback::OnsetDelay,
        plateau: 1,
    };

    /// The defaults `train` takes for `subject`'s recordings.
    pub fn for_recordings(subject: &Subject) -> &'static Self {
        if subject.has_protocol() {
            &Self::PAPER
        } else {
            &Self::CONTINUOUS
        }
    }

    /// In words, for `train`'s output.
    pub fn describe(&self) -> String {
        format!(
            "{} evidence, {}, {:.0} % {}{}, {}, up to {} components of {} starts, reg_covar {:e}",
            self.evidence.name(),
            at_end_words(self.at_end),
            100.0 * self.confidence,
            self.max_decision_ms
                .map_or("with no time limit".into(), |ms| format!(
                    "within {ms:.0} ms"
                )),
            plateau_words(self.plateau),
            lookback_words(self.lookback),
            self.max_components,
            self.gmm_starts,
            self.reg_covar
        )
    }
}

/// What a movement that ends undecided gets, in words, for `train`'s output.
pub fn at_end_words(at_end: AtEnd) -> &'static str {
    match at_end {
        AtEnd::Nothing => "no decision at an undecided movement's end",
        AtEnd::LeadingClass => "the leading class at an undecided movement's end",
    }
}

/// How a threshold pair's accuracy is read, in words, for `train`'s output.
pub fn plateau_words(steps: usize) -> String {
    match steps {
        CELL_ALONE => String::new(),
        steps => format!(" on a plateau of {}", grid_steps(steps)),
    }
}

/// Where the live evidence starts, in words, for `train`'s output.
pub fn lookback_words(lookback: Lookback) -> String {
    match lookback {
        Lookback::AT_ONSET => "live evidence from the onset".into(),
        Lookback::Given(s) => format!("live evidence from {:.0} ms before the onset", 1e3 * s),
        Lookback::OnsetDelay => "live evidence from the onset delay before the onset".into(),
    }
}

/// A ratio threshold th_r in words: a bound on 1 − α₂/α₁ for summed posteriors, a margin in nats
/// for summed log posteriors.
pub fn th_r_words(accumulation: Accumulation, th_r: f64) -> String {
    match accumulation {
        Accumulation::Posteriors => format!("{th_r:.2}"),
        Accumulation::LogPosteriors => format!("{th_r:.0} nats"),
    }
}

/// A time budget on the command line: milliseconds, or `none`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget(pub Option<f64>);

/// Reads `none` or a number of milliseconds (checked with the rest of the rule).
fn parse_budget(text: &str) -> Result<Budget, String> {
    match text.trim() {
        "none" => Ok(Budget(None)),
        ms => ms
            .parse()
            .map(|ms| Budget(Some(ms)))
            .map_err(|_| format!("'{text}' is neither a number of ms nor none")),
    }
}

/// How the cross-validated fits are made. Where an option is not given, [`Defaults`] say.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Cross-validation folds.
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Most Gaussian components per class (chosen by BIC from 1 up to this). Default: 3, the
    /// paper's; `train` takes 4 for recordings without a protocol.
    #[arg(long)]
    pub max_components: Option<usize>,
    /// Independent k-means++ starts of every GMM fit, the most likely fit kept (scikit-learn's
    /// `n_init`). More starts steady a fit whose first seeding places the components badly.
    /// Default: 1, scikit-learn's; `train` takes 5 for recordings without a protocol.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=100))]
    pub gmm_starts: Option<u16>,
    /// Added to every GMM covariance's diagonal (scikit-learn's `reg_covar`). On standardised
    /// channels (`--reducer none`) 1e-2 is a hundredth of a channel's variance: it keeps each
    /// class's mixture from wrapping its training frames so tightly that every new sample's
    /// posterior is near 0 or 1. Default: 1e-6, scikit-learn's; `train` takes 1e-2 for
    /// recordings without a protocol.
    #[arg(long, value_parser = parse_reg_covar, allow_hyphen_values = true)]
    pub reg_covar: Option<f64>,
    /// How movements are dealt into folds: `stratified` (shuffled, the paper's) or `blocked`
    /// (contiguous runs in time, which predicts a later part of a session). Default: stratified
    /// for recordings with a protocol, blocked for recordings without one (the two-Myo files).
    #[arg(long)]
    pub split: Option<Split>,
    /// The mean time from onset to decision the chosen thresholds may take, in ms, or `none`.
    /// When no thresholds within it reach the confidence, the most accurate within it are
    /// taken; when none decides within it, the fastest. Default: none; `train` takes 250 for
    /// recordings without a protocol.
    #[arg(long, value_parser = parse_budget)]
    pub max_decision_ms: Option<Budget>,
}

impl FitArgs {
    /// Most components per class, as given or by `defaults`.
    pub fn max_components(&self, defaults: &Defaults) -> usize {
        self.max_components.unwrap_or(defaults.max_components)
    }

    /// GMM starts, as given or by `defaults`.
    pub fn gmm_starts(&self, defaults: &Defaults) -> u16 {
        self.gmm_starts.unwrap_or(defaults.gmm_starts)
    }

    /// The covariance regularisation, as given or by `defaults`.
    pub fn reg_covar(&self, defaults: &Defaults) -> f64 {
        self.reg_covar.unwrap_or(defaults.reg_covar)
    }

    /// The per-class GMM parameters.
    pub fn direction(&self, defaults: &Defaults) -> DirectionParams {
        let paper = DirectionParams::default();
        DirectionParams {
            max_components: self.max_components(defaults),
            gmm: GmmParams {
                restarts: self.gmm_starts(defaults).into(),
                reg_covar: self.reg_covar(defaults),
                ..paper.gmm
            },
            ..paper
        }
    }

    /// The time budget, ms.
    pub fn max_decision_ms(&self, defaults: &Defaults) -> Option<f64> {
        self.max_decision_ms
            .map_or(defaults.max_decision_ms, |b| b.0)
    }

    /// The time budget, s.
    pub fn max_decision_s(&self, defaults: &Defaults) -> Option<f64> {
        self.max_decision_ms(defaults).map(|ms| ms / 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_is_two_ordered_shares_and_anything_else_is_refused() {
        assert_eq!(parse_part("0:0.65"), Ok((0.0, 0.65)));
        assert_eq!(parse_part(" 0.65 : 1 "), Ok((0.65, 1.0)));
        for bad in [
            "0.65", "0.5:0.5", "0.7:0.2", "-0.1:0.5", "0:1.5", "a:b", "1:1",
        ] {
            let err = parse_part(bad).unwrap_err();
            assert!(err.contains("FROM:TO"), "{bad}: {err}");
        }
    }

    #[test]
    fn a_budget_is_a_number_of_ms_or_none() {
        assert_eq!(parse_budget("200"), Ok(Budget(Some(200.0))));
        assert_eq!(parse_budget("none"), Ok(Budget(None)));
        let err = parse_budget("soon").unwrap_err();
        assert!(err.contains("neither a number of ms nor none"), "{err}");
    }

    #[test]
    fn a_reg_covar_is_a_finite_number_not_below_zero() {
        assert_eq!(parse_reg_covar("1e-2"), Ok(0.01));
        assert_eq!(parse_reg_covar("0"), Ok(0.0));
        for bad in ["-1e-3", "nan", "inf", "a"] {
            let err = parse_reg_covar(bad).unwrap_err();
            assert!(err.contains("finite number ≥ 0"), "{bad}: {err}");
        }
    }
}
