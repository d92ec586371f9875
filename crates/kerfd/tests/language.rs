//! The G-code language through kerfd: parameters and expressions on a line,
//! an O-word loop streamed line by line (it runs once its end arrives, as
//! LinuxCNC's MDI runs it), subroutines, messages as `[MSG:...]`, errors
//! that undo the statement, subroutine files from `[gcode] subroutine_path`.

mod common;

use common::*;
use kerf_grbl::status::MachineState;

#[test]
fn parameters_and_expressions_move_the_machine() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("#1 = 4").1, "ok");
    assert_eq!(c.command("#<_y> = [#1 * 2]").1, "error:20"); // read-only
    assert_eq!(c.command("#<y> = [#1 * 2]").1, "ok");
    assert_eq!(c.command("G0 X[#1 + 1] Y#<y> Z[SQRT[9]]").1, "ok");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [5.0, 8.0, 3.0]), "{end:?}");
}

#[test]
fn a_loop_runs_when_its_end_arrives_and_says_its_messages() {
    let d = start();
    let mut c = Client::connect(d.addr);
    let lines = [
        "F3000",
        "#1 = 0",
        "o100 while [#1 LT 3]",
        "  #1 = [#1 + 1]",
        "  G1 X[#1 * 2]",
        "  (DEBUG, pass #1)",
        "o100 endwhile",
    ];
    for l in &lines[..6] {
        assert_eq!(c.command(l).1, "ok", "{l}");
    }
    // Nothing has moved: the body waits for its end.
    assert!(near(mpos(&c.status()), [0.0, 0.0, 0.0]));
    let (before, answer) = c.command(lines[6]);
    assert_eq!(answer, "ok");
    assert_eq!(
        before,
        [
            "[MSG:pass 1.000000]",
            "[MSG:pass 2.000000]",
            "[MSG:pass 3.000000]"
        ]
    );
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [6.0, 0.0, 0.0]), "{end:?}");
}

#[test]
fn a_statement_that_fails_is_undone_and_says_why() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("#31 = 1").1, "ok");
    assert_eq!(c.command("o1 sub").1, "ok");
    assert_eq!(c.command("  #31 = [#31 + 1]").1, "ok");
    assert_eq!(c.command("  G0 X[10 / [#31 - 2]]").1, "ok");
    assert_eq!(c.command("o1 endsub").1, "ok");
    let (before, answer) = c.command("o1 call");
    assert_eq!(answer, "error:2");
    assert_eq!(before, ["[MSG:division by zero]"]);
    // #31 is as before the call (it failed with #31 = 2): undone.
    assert_eq!(c.command("G0 Y#31").1, "ok");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [0.0, 1.0, 0.0]), "{end:?}");
    let (before, answer) = c.command("(MSG, a plain message)");
    assert_eq!(
        (before, answer.as_str()),
        (vec!["[MSG:a plain message]".to_string()], "ok")
    );
    let (before, answer) = c.command("o<nowhere> call");
    assert_eq!(answer, "error:20");
    assert!(
        before[0].contains("o<nowhere> is not defined"),
        "{before:?}"
    );
}

#[test]
fn a_subroutine_file_on_the_path_is_called() {
    let dir = std::env::temp_dir().join(format!("kerfd-subs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("corner.ngc"),
        "o<corner> sub\n  G0 X#1 Y#2\n  (MSG, corner done)\no<corner> endsub [#1 + #2]\nM2\n",
    )
    .unwrap();
    let d = kerfd::server::Background::start(options(30.0, |c| {
        c.gcode.subroutine_path = vec![dir.display().to_string()];
    }))
    .expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    let (before, answer) = c.command("o<corner> call [3] [4]");
    assert_eq!(answer, "ok");
    assert_eq!(before, ["[MSG:corner done]"]);
    assert_eq!(c.command("G0 Z#<_value>").1, "ok");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [3.0, 4.0, 7.0]), "{end:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
