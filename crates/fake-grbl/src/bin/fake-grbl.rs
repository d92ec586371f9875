//! fake-grbl: a fake grbl 1.1h board on a pseudo-terminal.
//!
//! `fake-grbl [--link PATH] [--speed X] [--rx-buffer BYTES] [--soft-limits MM]
//! [--report-mask N] [--start X,Y,Z] [--g54 X,Y,Z] [--setting N=V]...
//! [--probe-z Z | --probe-box X0,Y0,Z0,X1,Y1,Z1] [--log FILE] [--path FILE]`
//! opens a pty pair, prints the device path kerf
//! (or any grbl sender) should open, links it at PATH if given, and plays a
//! grbl board on it until SIGINT or SIGTERM; then it writes its log (every
//! byte received, every line with its answer, bytes lost to overflow) to
//! FILE and the executed path (one `x,y,z` per planner block, on whole steps)
//! to the `--path` file.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use fake_grbl::{FakeGrbl, FakeOptions, RunOptions};
use serialport::SerialPort;

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

struct Args {
    link: Option<String>,
    speed: f64,
    options: FakeOptions,
    log: Option<String>,
    path: Option<String>,
}

const USAGE: &str = "fake-grbl [--link PATH] [--speed X] [--rx-buffer BYTES] [--soft-limits MM] [--report-mask N] [--start X,Y,Z] [--g54 X,Y,Z] [--setting N=V]... [--probe-z Z | --probe-box X0,Y0,Z0,X1,Y1,Z1] [--log FILE] [--path FILE]";

/// `X,Y,Z` in mm.
fn xyz(flag: &str, text: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{flag} expects X,Y,Z in mm, like 5,5,2"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("{flag} expects three numbers X,Y,Z, like 5,5,2")),
    }
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        link: None,
        speed: 1.0,
        options: FakeOptions::default(),
        log: None,
        path: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = |what: &str| it.next().ok_or_else(|| format!("{flag} needs {what}"));
        match flag.as_str() {
            "--link" => args.link = Some(value("a path")?),
            "--log" => args.log = Some(value("a file")?),
            "--path" => args.path = Some(value("a file")?),
            "--start" => args.options.start_mm = xyz("--start", &value("X,Y,Z")?)?,
            "--g54" => args.options.work_offset_mm = xyz("--g54", &value("X,Y,Z")?)?,
            "--setting" => {
                let text = value("N=V")?;
                let (id, v) = text
                    .split_once('=')
                    .and_then(|(n, v)| {
                        Some((n.trim().parse::<u16>().ok()?, v.trim().parse::<f64>().ok()?))
                    })
                    .ok_or_else(|| format!("--setting expects N=V, like 12=0.001, not {text:?}"))?;
                args.options.settings.push((id, v));
                if let Err((id, e)) = args.options.check_settings() {
                    return Err(format!(
                        "--setting ${id}: grbl refuses it: {}",
                        e.description()
                    ));
                }
            }
            "--speed" => {
                args.speed = value("a factor")?
                    .parse()
                    .map_err(|_| "--speed expects a number like 10".to_string())?;
                if !(args.speed.is_finite() && args.speed > 0.0) {
                    return Err("--speed must be positive".into());
                }
            }
            "--rx-buffer" => {
                args.options.rx_buffer_bytes = value("bytes")?
                    .parse()
                    .map_err(|_| "--rx-buffer expects a byte count like 128".to_string())?
            }
            "--report-mask" => {
                args.options.report_mask = value("a mask")?
                    .parse()
                    .map_err(|_| "--report-mask expects 0..3".to_string())?
            }
            "--probe-z" => {
                let z: f64 = value("a height, mm")?
                    .parse()
                    .ok()
                    .filter(|z: &f64| z.is_finite())
                    .ok_or("--probe-z expects the material's top in machine Z, mm, like -3")?;
                args.options.probe = Some(kerf_config::ProbeSurface {
                    plane_z_mm: Some(z),
                    box_mm: None,
                });
            }
            "--probe-box" => {
                let text = value("X0,Y0,Z0,X1,Y1,Z1")?;
                let v: Vec<f64> = text
                    .split(',')
                    .map(|t| t.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .ok()
                    .filter(|v: &Vec<f64>| v.len() == 6 && v.iter().all(|c| c.is_finite()))
                    .ok_or("--probe-box expects six numbers X0,Y0,Z0,X1,Y1,Z1 (machine mm)")?;
                let lo = [v[0].min(v[3]), v[1].min(v[4]), v[2].min(v[5])];
                let hi = [v[0].max(v[3]), v[1].max(v[4]), v[2].max(v[5])];
                args.options.probe = Some(kerf_config::ProbeSurface {
                    plane_z_mm: None,
                    box_mm: Some([lo, hi]),
                });
            }
            "--soft-limits" => {
                let mm: f64 = value("mm")?
                    .parse()
                    .map_err(|_| "--soft-limits expects mm like 200".to_string())?;
                args.options.soft_limits_mm = Some([[-mm, mm]; 3]);
            }
            "-h" | "--help" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other:?} (try --help)")),
        }
    }
    Ok(args)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args().map_err(|e| format!("fake-grbl: {e}"))?;
    // SAFETY: installing an async-signal-safe handler that only stores an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let (mut master, slave) = serialport::TTYPort::pair()?;
    master.set_timeout(Duration::from_millis(1))?;
    let path = slave.name().ok_or("the pty has no name")?;
    if let Some(link) = &args.link {
        let _ = std::fs::remove_file(link);
        std::os::unix::fs::symlink(&path, link)?;
    }
    println!("{path}");
    std::io::stdout().flush()?;
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !STOP.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(20));
            }
            stop.store(true, Ordering::Relaxed);
        })
    };
    let mut board = FakeGrbl::new(args.options);
    let result = fake_grbl::run(
        &mut master,
        &mut board,
        RunOptions {
            speed: args.speed,
            ..RunOptions::default()
        },
        &stop,
    );
    STOP.store(true, Ordering::Relaxed);
    let _ = watcher.join();
    drop(slave);
    if let Some(link) = &args.link {
        let _ = std::fs::remove_file(link);
    }
    if let Some(file) = &args.log {
        let log = board.log();
        let mut text = format!(
            "received {} bytes, buffered {}, overflowed {}, peak rx {}, resets {}\n",
            log.received.len(),
            log.buffered_bytes,
            log.overflowed_bytes,
            log.peak_rx_bytes,
            log.resets
        );
        for (line, answer) in &log.lines {
            text.push_str(&format!("{line}\t{}\n", answer.trim_end()));
        }
        std::fs::write(file, text)?;
    }
    if let Some(file) = &args.path {
        let mut text = String::new();
        for p in &board.log().path {
            text.push_str(&format!("{},{},{}\n", p[0], p[1], p[2]));
        }
        std::fs::write(file, text)?;
    }
    result?;
    Ok(())
}
