//! `reachcast train`: cross-validated thresholds, X and Y, and the model file, per subject.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use reachcast_evaluation::folds::Split;
use reachcast_evaluation::grid::{Grid, Lookback};
use reachcast_evaluation::train::{
    ALONG_PERCENTS, IntentionOrder, ReducerChoice, TrainOptions, Trained, Validation,
};
use reachcast_motion::evidence::{Accumulation, AtEnd};
use reachcast_motion::inputs::FeatureSet;
use reachcast_motion::model::IntentionDetector;
use reachcast_motion::reduce::{ReducerKind, ReducerParams};

use crate::data::{DataArgs, Defaults, FitArgs, at_end_words, th_r_words};

/// Options of `reachcast train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    #[command(flatten)]
    data: DataArgs,
    /// Feature reducer: none, pca, pca-nmf, fda, fda-imu, imu (the standardised IMU channels), or
    /// `auto`: of the five the paper compares (all but imu), the one whose cross-validated rule
    /// reaches the confidence soonest or, when none does, whose accuracy-time front runs highest
    /// up to the budget (or the slowest rule). Default: `auto` for recordings without a protocol
    /// (the two-Myo files), the paper's fda otherwise.
    #[arg(long, value_parser = parse_reducer)]
    reducer: Option<Reducer>,
    /// What the reducer reads per frame: `paper` (the frame's 28 channels),
    /// `rotation-since-onset` (also each armband's rotation since the intention turned to MOTION,
    /// integrated from its gyro: 46 inputs) or `time-since-onset` (also the seconds since then:
    /// 29 inputs).
    #[arg(long, default_value = "paper")]
    features: FeatureSet,
    /// What the evidence adds up per sample: `posteriors` (the paper's; th_r bounds
    /// 1 − α₂/α₁) or `log-posteriors` (the logs, each floored at −10, and th_r a margin in nats
    /// between the two leading classes, from a grid of 1-1000). Default: posteriors for
    /// recordings with a protocol, log-posteriors for recordings without one.
    #[arg(long)]
    evidence: Option<Accumulation>,
    /// What a movement that ends before either criterion holds gets: `nothing` (the paper's: no
    /// command) or `leading-class` (a command to the class its evidence leads with, once it has
    /// held 0.1 s of MOTION). Default: nothing for recordings with a protocol, leading-class for
    /// recordings without one.
    #[arg(long)]
    at_movement_end: Option<AtEnd>,
    /// Cross-validated accuracy the chosen thresholds must reach. Default: 0.95 for recordings
    /// with a protocol, 0.9 for recordings without one.
    #[arg(long)]
    confidence: Option<f64>,
    #[command(flatten)]
    fit: FitArgs,
    /// Order of the causal intention band-pass: 4 is the paper's; lower orders detect the onset
    /// sooner (less group delay); `auto`: of 4, 2 and 1, the one whose detector sees the movements'
    /// starts soonest on held-out recordings without missing more or seeing more false starts than
    /// the paper's. Default: `auto`, but 4 for protocol recordings of more than 4 classes, where
    /// an earlier start costs live accuracy that the choice does not see.
    #[arg(long, value_parser = parse_order)]
    intention_order: Option<IntentionOrder>,
    /// What reads REST or MOTION from the filtered speed: `hmm` (the paper's HMM filter) or
    /// `cusum` (a two-sided CUSUM on the HMM's two Gaussians, which forgets a long rest; on the
    /// same filter it detects as soon as the HMM).
    #[arg(long, default_value = "hmm")]
    intention_detector: Detector,
    /// The evidence a CUSUM needs for a change, in nats (a likelihood ratio of e^h).
    #[arg(long, default_value_t = 4.0)]
    cusum_threshold: f64,
    /// How long before the live onset a movement's live evidence starts, in ms (longer than 64
    /// samples is cut to 64), or `onset-delay`: the chosen intention detector's mean delay behind
    /// the segmented onsets on held-out recordings, which is where the thresholds' evidence
    /// starts. Default: 0 (the paper's) for recordings with a protocol, onset-delay for
    /// recordings without one.
    #[arg(long, value_parser = parse_lookback, allow_hyphen_values = true)]
    lookback_ms: Option<Lookback>,
    /// Choose the thresholds by the mean accuracy of each pair and the pairs within this many
    /// grid steps of it along both thresholds, so that a lone peak of the folds' luck loses to
    /// a plateau that carries over to new movements; 0 reads each pair alone (the paper's).
    /// Default: 0 for recordings with a protocol, 1 for recordings without one.
    #[arg(long)]
    plateau: Option<usize>,
    /// The model file; with several subjects, a folder that receives `<subject>.model.json` each.
    #[arg(long)]
    out: PathBuf,
}

/// A reducer kind, or `auto`.
#[derive(Debug, Clone, Copy)]
enum Reducer {
    /// Chosen by cross-validation.
    Auto,
    /// This one.
    Kind(ReducerKind),
}

/// Reads `auto` or a reducer kind.
fn parse_reducer(text: &str) -> Result<Reducer, String> {
    match text {
        "auto" => Ok(Reducer::Auto),
        kind => kind
            .parse()
            .map(Reducer::Kind)
            .map_err(|e| format!("{e}, or auto")),
    }
}

/// Reads `auto` or an order.
fn parse_order(text: &str) -> Result<IntentionOrder, String> {
    match text {
        "auto" => Ok(IntentionOrder::Chosen),
        n => n
            .parse()
            .map(IntentionOrder::Given)
            .map_err(|_| format!("'{n}' is neither an order (1-8) nor auto")),
    }
}

/// Reads `onset-delay` or a number of milliseconds (checked with the rest of the rule, which
/// refuses a negative or non-finite one).
fn parse_lookback(text: &str) -> Result<Lookback, String> {
    match text.trim() {
        "onset-delay" => Ok(Lookback::OnsetDelay),
        ms => ms
            .parse::<f64>()
            .map(|ms| Lookback::Given(ms / 1e3))
            .map_err(|_| format!("'{text}' is neither a number of ms nor onset-delay")),
    }
}

/// The intention detectors, by name.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Detector {
    /// The paper's HMM forward filter.
    Hmm,
    /// A two-sided CUSUM.
    Cusum,
}

/// A progress bar over the folds of one subject.
pub fn fold_bar(subject: &str, folds: usize) -> ProgressBar {
    let bar = ProgressBar::new(folds as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} folds {elapsed}")
            .expect("valid template"),
    );
    bar.set_prefix(subject.to_string());
    bar
}

/// The training options of `args`, with `defaults` where they are silent (unchecked).
fn train_options(args: &TrainArgs, defaults: &Defaults) -> TrainOptions {
    let (kind, choice) = match args.reducer {
        None => (ReducerKind::Fda, ReducerChoice::ByRecordings),
        Some(Reducer::Auto) => (ReducerKind::Fda, ReducerChoice::Chosen),
        Some(Reducer::Kind(kind)) => (kind, ReducerChoice::Given),
    };
    let mut options = TrainOptions::new(ReducerParams::new(kind));
    options.reducer_choice = choice;
    options.features = args.features;
    options.rule.grid = Grid {
        at_end: args.at_movement_end.unwrap_or(defaults.at_end),
        ..Grid::of(args.evidence.unwrap_or(defaults.evidence))
    };
    options.rule.confidence = args.confidence.unwrap_or(defaults.confidence);
    options.rule.folds = args.fit.folds;
    options.rule.split = args.fit.split;
    options.rule.max_decision_s = args.fit.max_decision_s(defaults);
    options.rule.lookback = args.lookback_ms.unwrap_or(defaults.lookback);
    options.rule.plateau = args.plateau.unwrap_or(defaults.plateau);
    options.direction = args.fit.direction(defaults);
    options.intention_order = args.intention_order.unwrap_or(IntentionOrder::ByRecordings);
    options.intention_detector = match args.intention_detector {
        Detector::Hmm => IntentionDetector::Hmm,
        Detector::Cusum => IntentionDetector::Cusum {
            threshold: args.cusum_threshold,
        },
    };
    options
}

/// Runs `train`.
pub fn run(args: &TrainArgs) -> Result<(), Box<dyn std::error::Error>> {
    // Checked with either defaults before the recordings are read: a bad option fails at once.
    for defaults in [&Defaults::PAPER, &Defaults::CONTINUOUS] {
        train_options(args, defaults).check()?;
    }
    let subjects = args.data.subjects()?;
    if subjects.len() > 1 {
        std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    }
    for subject in &subjects {
        let started = Instant::now();
        let defaults = Defaults::for_recordings(subject);
        let options = train_options(args, defaults).check()?;
        let bar = fold_bar(
            &subject.name,
            options.cross_validations(subject) * options.rule().folds(),
        );
        let trained = options.fit(subject, &|| bar.inc(1))?;
        bar.finish_and_clear();
        let path = if subjects.len() > 1 {
            args.out.join(format!("{}.model.json", subject.name))
        } else {
            args.out.clone()
        };
        trained.model.save(&path)?;
        let (chosen, other) = (&trained.chosen, &trained.other);
        let cell = chosen.selection.cell;
        let inputs = match trained.model.features {
            FeatureSet::Paper => String::new(),
            features => format!(" on {} inputs", features.name()),
        };
        let accumulation = trained.model.rule.accumulation;
        let evidence = match accumulation {
            Accumulation::Posteriors => String::new(),
            accumulation => format!(", {} evidence", accumulation.name()),
        };
        let th_r = th_r_words(accumulation, cell.ratio_threshold);
        let at_end = match trained.model.rule.at_end {
            AtEnd::Nothing => String::new(),
            at_end => format!(", {}", at_end_words(at_end)),
        };
        println!(
            "{}: {} movements of {} classes; {} reducer{inputs}{evidence}{at_end}, {} folds: th_r = {th_r}, th_s = {:.0} → {:.1} ± {:.1} % in {:.0} ± {:.0} ms ({:.0} % of the movement), {}; X = {}, Y = {}, {} FSM; {} ({:.1} s)",
            subject.name,
            trained.movements,
            subject.classes.len(),
            trained.model.reducer.kind().name(),
            chosen.split.name(),
            cell.sum_threshold,
            100.0 * cell.accuracy,
            100.0 * cell.accuracy_std,
            1e3 * cell.time_s,
            1e3 * cell.time_std_s,
            100.0 * cell.share_of_movement,
            chosen.selection.describe(),
            trained.model.fsm.x,
            trained.model.fsm.y,
            trained.model.fsm.mode.name(),
            path.display(),
            started.elapsed().as_secs_f64()
        );
        if !subject.has_protocol() {
            println!(
                "  recordings without a protocol: {} unless given",
                defaults.describe()
            );
        }
        for v in [chosen, other] {
            println!("  {}", along(v));
        }
        if let Some(ranking) = trained.reducer_ranking {
            println!(
                "  reducer: {} ranks first on {} folds, {} ({})",
                trained.model.reducer.kind().name(),
                chosen.split.name(),
                ranking.describe(),
                trained
                    .reducers
                    .iter()
                    .map(|t| {
                        let c = t.validation.selection.cell;
                        let area = t
                            .front_area
                            .map_or(String::new(), |a| format!(", front {:.1} %", 100.0 * a));
                        format!(
                            "{} {:.1} % in {:.0} ms{area}",
                            t.kind.name(),
                            100.0 * c.accuracy,
                            1e3 * c.time_s
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("; ")
            );
        }
        println!(
            "  gap, stratified − blocked: {} points at {} % of the movement; {:+.1} points for the chosen rule",
            ALONG_PERCENTS
                .iter()
                .enumerate()
                .map(|(i, _)| format!("{:+.1}", 100.0 * (gap(&trained, |v| v.accuracy_along[i]))))
                .collect::<Vec<_>>()
                .join(" / "),
            ALONG_PERCENTS.map(|p| p.to_string()).join("/"),
            100.0 * gap(&trained, |v| v.selection.cell.accuracy)
        );
        let lookback = trained.model.rule.lookback;
        if lookback > 0 || trained.lookback_from.is_some() {
            let why = match trained
                .lookback_from
                .map(|s| (s.onset_delay_ms, s.held_out))
            {
                Some((Some(ms), held_out)) => format!(
                    ": the intention detector's mean onset delay behind the segmentation on {}, {ms:.0} ms",
                    scored_on(held_out)
                ),
                Some((None, _)) => {
                    ": the intention detector saw no onset to take the delay of".into()
                }
                None => String::new(),
            };
            println!(
                "  lookback: live evidence starts {lookback} samples ({:.0} ms) before the live onset{why}",
                1e3 * lookback as f64 / subject.sample_rate_hz()
            );
        }
        if !trained.intention.is_empty() {
            println!(
                "  intention filter: order {} chosen on {} ({})",
                trained.model.intention.order,
                scored_on(trained.intention.iter().all(|(_, s)| s.held_out)),
                trained
                    .intention
                    .iter()
                    .map(|(order, s)| format!(
                        "order {order}: onset seen {} after the segmented one, {:.0} % of movements, {:.1} false onsets a minute",
                        s.onset_delay_ms
                            .map_or("never".into(), |d| format!("{d:.0} ms")),
                        100.0 * s.detected,
                        s.false_onsets_per_min
                    ))
                    .collect::<Vec<_>>()
                    .join("; ")
            );
        }
    }
    Ok(())
}

/// What the intention detector was scored on, in words.
fn scored_on(held_out: bool) -> &'static str {
    if held_out {
        "held-out recordings"
    } else {
        "its one recording, not held out"
    }
}

/// One split's accuracy along the movement and its selected rule, in one line.
fn along(v: &Validation) -> String {
    let c = v.selection.cell;
    format!(
        "{:>10} folds: {} % at {} % of the movement; rule {:.1} % in {:.0} ms",
        v.split.name(),
        v.accuracy_along
            .iter()
            .map(|a| format!("{:.1}", 100.0 * a))
            .collect::<Vec<_>>()
            .join(" / "),
        ALONG_PERCENTS.map(|p| p.to_string()).join("/"),
        100.0 * c.accuracy,
        1e3 * c.time_s
    )
}

/// Stratified minus blocked of one figure.
fn gap(trained: &Trained, figure: impl Fn(&Validation) -> f64) -> f64 {
    let sign = match trained.chosen.split {
        Split::Stratified => 1.0,
        Split::Blocked => -1.0,
    };
    // + 0.0 turns a −0.0 into 0.0.
    sign * (figure(&trained.chosen) - figure(&trained.other)) + 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        train: TrainArgs,
    }

    fn options_of(line: &str, defaults: &Defaults) -> TrainOptions {
        let words = ["train", "--data", "d", "--out", "m.json"];
        let args = words.into_iter().chain(line.split_whitespace());
        train_options(&Command::parse_from(args).train, defaults)
    }

    /// Most components, starts and covariance regularisation.
    fn mixtures(options: &TrainOptions) -> (usize, usize, f64) {
        let d = &options.direction;
        (d.max_components, d.gmm.restarts, d.gmm.reg_covar)
    }

    #[test]
    fn recordings_without_a_protocol_take_the_continuous_defaults_and_flags_override_each() {
        let continuous = options_of("", &Defaults::CONTINUOUS);
        let grid = Grid::of(Accumulation::LogPosteriors);
        assert_eq!(continuous.rule.grid.at_end, AtEnd::LeadingClass);
        assert_eq!(continuous.rule.grid.ratios, grid.ratios);
        assert_eq!(continuous.rule.confidence, 0.9);
        assert_eq!(continuous.rule.max_decision_s, Some(0.25));
        assert_eq!(continuous.rule.lookback, Lookback::OnsetDelay);
        assert_eq!(continuous.rule.plateau, 1);
        assert_eq!(mixtures(&continuous), (4, 5, 1e-2));

        let paper = options_of("", &Defaults::PAPER);
        assert_eq!(paper.rule.grid, Grid::of(Accumulation::Posteriors));
        assert_eq!(paper.rule.confidence, 0.95);
        assert_eq!(paper.rule.max_decision_s, None);
        assert_eq!(paper.rule.lookback, Lookback::Given(0.0));
        assert_eq!(paper.rule.plateau, 0);
        assert_eq!(mixtures(&paper), (3, 1, 1e-6));
        assert_eq!(paper.direction, TrainOptions::new(paper.reducer).direction);

        let given = options_of(
            "--evidence posteriors --confidence 0.8 --max-decision-ms none --max-components 2 \
             --gmm-starts 3 --reg-covar 1e-4 --at-movement-end nothing --lookback-ms 0 \
             --plateau 0",
            &Defaults::CONTINUOUS,
        );
        assert_eq!(given.rule.grid, Grid::of(Accumulation::Posteriors));
        assert_eq!(given.rule.lookback, Lookback::Given(0.0));
        assert_eq!(given.rule.plateau, 0);
        assert_eq!(given.rule.confidence, 0.8);
        assert_eq!(given.rule.max_decision_s, None);
        assert_eq!(mixtures(&given), (2, 3, 1e-4));
        let budget = options_of(
            "--max-decision-ms 250 --at-movement-end leading-class",
            &Defaults::PAPER,
        );
        assert_eq!(budget.rule.max_decision_s, Some(0.25));
        assert_eq!(budget.rule.grid.at_end, AtEnd::LeadingClass);
        assert_eq!(options_of("--plateau 2", &Defaults::PAPER).rule.plateau, 2);
        let lookback = |words| options_of(words, &Defaults::PAPER).rule.lookback;
        assert_eq!(lookback("--lookback-ms 120"), Lookback::Given(0.12));
        assert_eq!(lookback("--lookback-ms onset-delay"), Lookback::OnsetDelay);
    }

    #[test]
    fn a_lookback_that_is_not_a_time_before_the_onset_is_refused() {
        let words = ["train", "--data", "d", "--out", "m.json", "--lookback-ms"];
        let Err(err) = Command::try_parse_from(words.into_iter().chain(["soon"])) else {
            panic!("'soon' was read as a lookback");
        };
        assert!(
            err.to_string()
                .contains("'soon' is neither a number of ms nor onset-delay"),
            "{err}"
        );
        for ms in ["-10", "NaN", "inf"] {
            let err = options_of(&format!("--lookback-ms {ms}"), &Defaults::PAPER)
                .check()
                .unwrap_err();
            assert!(
                err.to_string()
                    .contains("the lookback must be 0 or more milliseconds"),
                "{ms}: {err}"
            );
        }
    }
}
