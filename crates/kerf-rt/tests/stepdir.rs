//! Step/dir generation, checked on its VCD trace: at every sample the step
//! count per axis equals the commanded position rounded to steps; no pulse or
//! gap is shorter than the minimum pulse width; a direction change leads the
//! next step by the setup time and never falls inside a pulse.

use std::collections::HashMap;
use std::io::Write;
use std::sync::{Arc, Mutex};

use kerf_rt::stepdir::{self, StepAxis, StepDir, StepDirConfig};
use kerf_rt::testing::{self, VecSource};
use kerf_rt::{Backend, BackendError, Control, Item, LoopConfig, Sample, run_job};
use proptest::prelude::*;

const PERIOD_S: f64 = 0.001;
const SPM: f64 = 800.0;

fn config() -> StepDirConfig {
    StepDirConfig::from_config(&kerf_config::Config::builtin()).unwrap()
}

/// A `Write` the test can read back after the writer thread is done.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Vec<u8>>>);

impl Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Value changes per signal name, from a VCD text.
fn parse_vcd(text: &str) -> HashMap<String, Vec<(u64, bool)>> {
    let mut names = HashMap::new();
    let mut changes: HashMap<String, Vec<(u64, bool)>> = HashMap::new();
    let mut t = 0u64;
    let mut body = false;
    for line in text.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        if !body {
            if words.first() == Some(&"$var") {
                assert_eq!(words.len(), 6, "{line}");
                names.insert(words[3].to_string(), words[4].to_string());
            }
            body = words.first() == Some(&"$enddefinitions");
            continue;
        }
        if let Some(ts) = line.strip_prefix('#') {
            let nt: u64 = ts.parse().unwrap();
            assert!(nt >= t, "time goes forward: {t} then {nt}");
            t = nt;
        } else if let Some(id) = line.strip_prefix('0').or_else(|| line.strip_prefix('1')) {
            let name = names.get(id).unwrap_or_else(|| panic!("unknown id {id}"));
            changes
                .entry(name.clone())
                .or_default()
                .push((t, line.starts_with('1')));
        } else {
            assert!(line.starts_with('$'), "{line}");
        }
    }
    changes
}

/// Runs `samples` through the step generator as fast as possible, then checks
/// the trace against them.
fn check(samples: &[Sample]) -> kerf_rt::Report {
    let cfg = config();
    let out = Shared::default();
    let mut sd = StepDir::new(cfg.clone(), Some(Box::new(out.clone())))
        .unwrap()
        .as_fast_as_possible();
    let mut setup = testing::setup_xyz(PERIOD_S, [0.0; 3]);
    setup.start_mm = samples[0].pos_mm;
    let items = samples.iter().map(|s| Item::Sample(*s)).collect();
    let report = run_job(
        &mut VecSource::new(items),
        &mut sd,
        &setup,
        &loop_cfg(),
        &Control::new(),
    )
    .unwrap();
    assert!(report.outcome.is_completed(), "{:?}", report.outcome);
    let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
    let trace = parse_vcd(&text);
    let w = (cfg.min_pulse_s * 1e9).ceil() as u64;
    let ds = (cfg.dir_setup_s * 1e9).ceil() as u64;
    let origin = (samples[0].t_s * 1e9).round() as u64;
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        let step = &trace[&format!("{axis}_step")];
        let dir = &trace[&format!("{axis}_dir")];
        assert_eq!(step[0], (0, false), "{axis}: step starts low");
        assert_eq!(dir[0], (0, true), "{axis}: dir starts high (positive)");
        // Pulses: alternate, high and low for at least the pulse width.
        for k in 1..step.len() {
            assert_ne!(step[k].1, step[k - 1].1, "{axis}: step toggles");
            if k >= 2 {
                assert!(
                    step[k].0 - step[k - 1].0 >= w,
                    "{axis}: {}ns level at {}",
                    step[k].0 - step[k - 1].0,
                    step[k - 1].0
                );
            }
        }
        // Direction: changes only while step is low, and leads the next rise by the setup time.
        for &(td, _) in &dir[1..] {
            let level = step
                .iter()
                .take_while(|(t, _)| *t <= td)
                .last()
                .is_some_and(|e| e.1);
            let fell_now = step.iter().any(|&(t, v)| t == td && !v);
            assert!(
                !level || fell_now,
                "{axis}: dir changed during a pulse at {td}"
            );
            if let Some(&(tr, _)) = step.iter().find(|&&(t, v)| v && t >= td) {
                assert!(tr - td >= ds, "{axis}: dir at {td}, step at {tr}");
            }
        }
        // The count at every sample is the commanded position rounded to steps.
        let rises: Vec<(u64, i64)> = step
            .iter()
            .filter(|e| e.1)
            .map(|&(t, _)| {
                let up = dir.iter().take_while(|(td, _)| *td <= t).last().unwrap().1;
                (t, if up { 1 } else { -1 })
            })
            .collect();
        let mut count = (samples[0].pos_mm[i] * SPM).round() as i64;
        let mut r = 0;
        for s in samples {
            let t = (s.t_s * 1e9).round() as u64 - origin;
            while r < rises.len() && rises[r].0 <= t {
                count += rises[r].1;
                r += 1;
            }
            assert_eq!(
                count,
                (s.pos_mm[i] * SPM).round() as i64,
                "{axis} at t = {} s",
                s.t_s
            );
        }
        assert_eq!(r, rises.len(), "{axis}: no step after the last sample");
    }
    report
}

fn loop_cfg() -> LoopConfig {
    LoopConfig {
        period_s: PERIOD_S,
        lead_s: 0.05,
        fifo_priority: 0,
        lock_memory: false,
        spin_s: 0.0,
        producer_fifo: true,
    }
}

fn there_and_back() -> Vec<Sample> {
    let items = testing::chain(
        vec![
            testing::smooth_line(&[0.0; 3], &[12.3, -4.56, 0.789], 0.5, PERIOD_S, 1),
            testing::smooth_line(&[12.3, -4.56, 0.789], &[-1.0, 2.0, 0.0], 0.7, PERIOD_S, 2),
        ],
        PERIOD_S,
    );
    testing::samples(&items)
}

#[test]
fn step_count_equals_rounded_position_at_every_sample_and_pulses_are_wide_enough() {
    let report = check(&there_and_back());
    assert!(
        report.backend_summary.contains("x: "),
        "{}",
        report.backend_summary
    );
    assert!(
        report.backend_summary.contains("highest step rate"),
        "{}",
        report.backend_summary
    );
}

#[test]
fn summary_counts_every_step_and_the_highest_rate() {
    let samples = there_and_back();
    let setup = testing::setup_xyz(PERIOD_S, [0.0; 3]);
    let s = stepdir::prepass(&config(), &setup, samples.iter().copied()).unwrap();
    // x goes 0 -> 12.3 -> -1: 9840 + 10640 steps.
    assert_eq!(s.axes[0].pulses, 9840 + 10640);
    assert_eq!(s.axes[0].count, -800);
    assert_eq!(s.axes[1].count, 1600);
    // Peak speed on x, in the first move: 1.875 * 12.3 mm / 0.5 s.
    let peak = 1.875 * 12.3 / 0.5 * SPM;
    assert!(
        (s.axes[0].peak_rate_hz - peak).abs() < peak * 0.01,
        "{} vs {peak}",
        s.axes[0].peak_rate_hz
    );
    assert_eq!(s.samples, samples.len() as u64);
}

#[test]
fn oscillation_around_a_half_step_keeps_count_and_timing() {
    // Dithering across 0.5 steps every sample: a step and its reversal each period.
    let half = 0.5 / SPM;
    let samples: Vec<Sample> = (0..200)
        .map(|k| {
            let x = if k == 0 {
                0.0
            } else if k % 2 == 1 {
                half + 1e-7
            } else {
                half - 1e-7
            };
            Sample::new(k as f64 * PERIOD_S, &[x, 0.0, 0.0])
        })
        .collect();
    check(&samples);
}

#[test]
fn an_axis_above_its_maximum_step_rate_is_refused_by_the_prepass() {
    // 0.4 mm in one period is 320 000 steps/s; the axis allows 250 000.
    let samples = [
        Sample::new(0.0, &[0.0; 3]),
        Sample::new(PERIOD_S, &[0.0, 0.4, 0.0]),
    ];
    let setup = testing::setup_xyz(PERIOD_S, [0.0; 3]);
    match stepdir::prepass(&config(), &setup, samples) {
        Err(BackendError::StepRate {
            axis,
            rate_hz,
            max_hz,
        }) => {
            assert_eq!(axis, "y");
            assert!((rate_hz - 320_000.0).abs() < 1.0, "{rate_hz}");
            assert_eq!(max_hz, 250_000.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn pulses_that_cannot_fit_before_the_next_sample_are_refused_by_the_prepass() {
    // With a 20 us direction setup, a reversal right after a step at a sample
    // makes the next period's pulses (249 900 steps/s, within the rate) start
    // 22 us late; the last would land after its sample.
    let cfg = StepDirConfig {
        dir_setup_s: 20e-6,
        ..config()
    };
    let s1 = 1.500_000_1;
    let samples = [
        Sample::new(0.0, &[0.0; 3]),
        Sample::new(PERIOD_S, &[s1 / SPM, 0.0, 0.0]),
        Sample::new(2.0 * PERIOD_S, &[(s1 - 249.9) / SPM, 0.0, 0.0]),
    ];
    let setup = testing::setup_xyz(PERIOD_S, [0.0; 3]);
    let err = stepdir::prepass(&cfg, &setup, samples).unwrap_err();
    assert!(
        matches!(&err, BackendError::Pulses { axis, dir_setup_ns: 20_000, .. } if axis == "x"),
        "{err:?}"
    );
    assert!(err.to_string().contains("axis x cannot fit"), "{err}");
    // The same stream a little slower fits.
    let slower = [
        samples[0],
        samples[1],
        Sample::new(2.0 * PERIOD_S, &[(s1 - 240.0) / SPM, 0.0, 0.0]),
    ];
    stepdir::prepass(&cfg, &setup, slower).unwrap();
}

#[test]
fn a_first_sample_away_from_the_start_is_an_error_not_a_burst() {
    let setup = testing::setup_xyz(PERIOD_S, [0.0; 3]);
    let err =
        stepdir::prepass(&config(), &setup, [Sample::new(0.0, &[1.0, 0.0, 0.0])]).unwrap_err();
    assert!(matches!(err, BackendError::StepRate { .. }), "{err:?}");
}

#[test]
fn a_maximum_rate_the_pulse_width_cannot_reach_is_refused() {
    let cfg = StepDirConfig {
        axes: vec![StepAxis {
            name: "x".into(),
            steps_per_mm: 800.0,
            max_step_rate_hz: 300_000.0,
        }],
        min_pulse_s: 2e-6,
        dir_setup_s: 1e-6,
    };
    let err = StepDir::new(cfg.clone(), None).err().unwrap();
    assert!(
        matches!(&err, BackendError::PulseRate { fastest_hz, .. } if *fastest_hz == 250_000.0),
        "{err:?}"
    );
    assert!(err.to_string().contains("max_step_rate_hz"), "{err}");
    let err = StepDir::new(
        StepDirConfig {
            min_pulse_s: -1.0,
            ..cfg
        },
        None,
    )
    .err()
    .unwrap();
    assert!(
        matches!(
            err,
            BackendError::Setting {
                key: "stepdir.min_pulse_s",
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn a_sample_that_is_not_a_step_count_or_goes_back_in_time_is_named() {
    let setup = testing::setup_xyz(PERIOD_S, [0.0; 3]);
    let err = stepdir::prepass(
        &config(),
        &setup,
        [
            Sample::new(0.0, &[0.0; 3]),
            Sample::new(PERIOD_S, &[f64::NAN, 0.0, 0.0]),
        ],
    )
    .unwrap_err();
    assert!(
        matches!(&err, BackendError::Sample { problem: kerf_rt::SampleProblem::NotAStepCount { axis, .. }, .. } if axis == "x"),
        "{err:?}"
    );
    let err = stepdir::prepass(
        &config(),
        &setup,
        [
            Sample::new(PERIOD_S, &[0.0; 3]),
            Sample::new(0.0, &[0.0; 3]),
        ],
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            BackendError::Sample {
                problem: kerf_rt::SampleProblem::BackInTime,
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn stepdir_passes_the_backend_conformance_checks() {
    testing::conformance(|| StepDir::new(config(), Some(Box::new(std::io::sink()))).unwrap())
        .unwrap();
}

#[test]
fn finish_without_a_trace_still_summarises() {
    let mut sd = StepDir::new(config(), None).unwrap();
    sd.start(&testing::setup_xyz(PERIOD_S, [0.0; 3])).unwrap();
    sd.execute(&Sample::new(0.0, &[0.0; 3])).unwrap();
    sd.execute(&Sample::new(PERIOD_S, &[0.01, 0.0, 0.0]))
        .unwrap();
    let s = sd.finish().unwrap();
    assert!(s.contains("x: 8 steps"), "{s}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Any stream within 80 % of the step rate, reversals and dithering
    /// included, keeps the count exact and the pulses wide enough.
    #[test]
    fn random_streams_keep_count_and_pulse_width(
        start in prop::array::uniform3(-5.0f64..5.0),
        deltas in prop::collection::vec(prop::array::uniform3(-0.25f64..0.25), 1..200),
        dither in prop::collection::vec(any::<bool>(), 200),
    ) {
        let mut pos = start;
        let mut samples = vec![Sample::new(0.0, &pos)];
        for (k, d) in deltas.iter().enumerate() {
            for i in 0..3 {
                // Either a free move or a hop across the nearest half step.
                pos[i] = if dither[k] { ((pos[i] * SPM).round() + 0.5 + d[i] * 1e-3) / SPM } else { pos[i] + d[i] };
            }
            samples.push(Sample::new((k + 1) as f64 * PERIOD_S, &pos));
        }
        // Keep only streams within the rate the property promises.
        let ok = samples.windows(2).all(|w| (0..3).all(|i| (w[1].pos_mm[i] - w[0].pos_mm[i]).abs() <= 0.25));
        prop_assume!(ok);
        check(&samples);
    }
}
