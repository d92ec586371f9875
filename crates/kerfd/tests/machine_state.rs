//! kerfd and the machine state of issue 12: G10 from a sender changes the work
//! offsets, `$#` reports them, the state file keeps them across a restart; M6
//! pauses with a message until cycle start; G38.2 stops on the config's probe
//! surface and `$#` reports it.

mod common;

use common::{Client, mpos, near, options};
use kerf_grbl::status::MachineState;
use kerfd::server::Background;

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("kerfd-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn g10_from_a_sender_is_reported_by_dollar_hash_and_kept_across_a_restart() {
    let dir = temp_dir("state");
    let config = dir.join("mill.toml");
    let start = || {
        let mut o = options(30.0, |_| {});
        o.config_path = Some(config.clone());
        Background::start(o).expect("kerfd starts")
    };
    {
        let d = start();
        let mut c = Client::connect(d.addr);
        assert_eq!(c.command("G10 L2 P2 X10 Y-20 Z5").1, "ok");
        assert_eq!(c.command("G0 X30 Y40").1, "ok");
        c.wait_state(MachineState::Idle);
        assert_eq!(c.command("G28.1").1, "ok");
        let (report, ok) = c.command("$#");
        assert_eq!(ok, "ok");
        assert!(
            report.iter().any(|l| l == "[G55:10.000,-20.000,5.000]"),
            "{report:?}"
        );
        assert!(
            report.iter().any(|l| l == "[G28:30.000,40.000,0.000]"),
            "{report:?}"
        );
    }
    let text = std::fs::read_to_string(dir.join("mill.state.toml")).unwrap();
    assert!(text.contains("G55 = [10.0, -20.0, 5.0"), "{text}");
    {
        let d = start();
        let mut c = Client::connect(d.addr);
        let (report, _) = c.command("$#");
        assert!(
            report.iter().any(|l| l == "[G55:10.000,-20.000,5.000]"),
            "{report:?}"
        );
        assert!(
            report.iter().any(|l| l == "[G28:30.000,40.000,0.000]"),
            "{report:?}"
        );
        // G55 X0 Y0 goes to the stored origin.
        assert_eq!(c.command("G55 G0 X0 Y0 Z0").1, "ok");
        let end = c.wait_state(MachineState::Idle);
        assert!(near(mpos(&end), [10.0, -20.0, 5.0]), "{end:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_tool_change_pauses_with_a_message_until_cycle_start() {
    let dir = temp_dir("tools");
    let config = dir.join("mill.toml");
    std::fs::write(dir.join("mill.tbl"), "T3 P3 Z+25 D6 ;end mill\n").unwrap();
    let mut o = options(30.0, |_| {});
    o.config_path = Some(config);
    let d = Background::start(o).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("G0 X5").1, "ok");
    assert_eq!(c.command("T3 M6").1, "ok");
    c.send(b"G43 G0 Z0\n");
    let held = c.wait_state(MachineState::Hold { complete: true });
    assert!(near(mpos(&held), [5.0, 0.0, 0.0]), "{held:?}");
    assert!(
        c.log
            .iter()
            .any(|l| l == "[MSG:Change to tool 3, then cycle start]"),
        "{:?}",
        c.log
    );
    c.send(b"~");
    assert_eq!(c.line(), "ok");
    let end = c.wait_state(MachineState::Idle);
    // G43 H3 (the tool in the spindle): Z0 is 25 mm up in machine coordinates.
    assert!(near(mpos(&end), [5.0, 0.0, 25.0]), "{end:?}");
    let (report, _) = c.command("$#");
    assert!(report.iter().any(|l| l == "[TLO:25.000]"), "{report:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn g38_2_stops_on_the_probe_surface_and_dollar_hash_reports_it() {
    let o = options(30.0, |c| {
        c.probe = Some(kerf_config::ProbeSurface {
            plane_z_mm: Some(-4.0),
            box_mm: None,
        });
    });
    let d = Background::start(o).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("G0 X1 Y2 Z10").1, "ok");
    assert_eq!(c.command("G38.2 Z-20 F300").1, "ok");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [1.0, 2.0, -4.0]), "{end:?}");
    let (report, _) = c.command("$#");
    assert!(
        report.iter().any(|l| l == "[PRB:1.000,2.000,-4.000:1]"),
        "{report:?}"
    );
    // G38.2 that touches nothing is refused before it moves.
    let (_, answer) = c.command("G38.2 X50 F300");
    assert!(answer.starts_with("error:"), "{answer}");
}
