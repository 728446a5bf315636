//! Reading `--data` folders into segmented, labelled subjects.

use clap::Args;
use reachcast_datasets::{RecordingFormat, Session, open_with};
use reachcast_evaluation::Subject;
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::movements::{part_at_rest, segmentation_for};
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

/// How the cross-validated fits are made.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Cross-validation folds.
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// Most Gaussian components per class (chosen by BIC from 1 up to this).
    #[arg(long, default_value_t = 3)]
    pub max_components: usize,
    /// Independent k-means++ starts of every GMM fit, the most likely fit kept (scikit-learn's
    /// `n_init`, whose default is 1). More starts steady a fit whose first seeding places the
    /// components badly.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=100))]
    pub gmm_starts: u16,
    /// Added to every GMM covariance's diagonal (scikit-learn's `reg_covar`, whose default is
    /// 1e-6). On standardised channels (`--reducer none`) 1e-2 is a hundredth of a channel's
    /// variance: it keeps each class's mixture from wrapping its training frames so tightly
    /// that every new sample's posterior is near 0 or 1.
    #[arg(long, default_value = "1e-6", value_parser = parse_reg_covar, allow_hyphen_values = true)]
    pub reg_covar: f64,
    /// How movements are dealt into folds: `stratified` (shuffled, the paper's) or `blocked`
    /// (contiguous runs in time, which predicts a later part of a session). Default: stratified
    /// for recordings with a protocol, blocked for recordings without one (the two-Myo files).
    #[arg(long)]
    pub split: Option<Split>,
    /// The mean time from onset to decision the chosen thresholds may take, in ms. When no
    /// thresholds within it reach the confidence, the most accurate within it are taken; when
    /// none decides within it, the fastest.
    #[arg(long)]
    pub max_decision_ms: Option<f64>,
}

impl FitArgs {
    /// The per-class GMM parameters.
    pub fn direction(&self) -> DirectionParams {
        let defaults = DirectionParams::default();
        DirectionParams {
            max_components: self.max_components,
            gmm: GmmParams {
                restarts: self.gmm_starts.into(),
                reg_covar: self.reg_covar,
                ..defaults.gmm
            },
            ..defaults
        }
    }

    /// The time budget, s.
    pub fn max_decision_s(&self) -> Option<f64> {
        self.max_decision_ms.map(|ms| ms / 1e3)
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
    fn a_reg_covar_is_a_finite_number_not_below_zero() {
        assert_eq!(parse_reg_covar("1e-2"), Ok(0.01));
        assert_eq!(parse_reg_covar("0"), Ok(0.0));
        for bad in ["-1e-3", "nan", "inf", "a"] {
            let err = parse_reg_covar(bad).unwrap_err();
            assert!(err.contains("finite number ≥ 0"), "{bad}: {err}");
        }
    }
}
