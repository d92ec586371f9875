//! The dependency graph as `docs/ARCHITECTURE.md` states it, checked against
//! the manifests (`cargo metadata`): the table of the crates' dependencies on
//! each other must be exactly what the manifests say, each crate may use only
//! crates listed before it (data flows one way), and the outside crates that
//! carry a boundary (tokio, serial ports, the grammar) stay where the table
//! confines them.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace root")
        .to_path_buf()
}

/// The rows of the table between `<!-- NAME: begin -->` and `<!-- NAME: end -->`:
/// first cell, then the comma-separated second cell, in order.
fn table(doc: &str, name: &str) -> Vec<(String, BTreeSet<String>)> {
    let begin = format!("<!-- {name}: begin -->");
    let end = format!("<!-- {name}: end -->");
    let start = doc
        .find(&begin)
        .unwrap_or_else(|| panic!("docs/ARCHITECTURE.md has no `{begin}`"));
    let stop = doc[start..]
        .find(&end)
        .unwrap_or_else(|| panic!("docs/ARCHITECTURE.md has no `{end}`"))
        + start;
    doc[start + begin.len()..stop]
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with('|'))
        .skip(2) // header and its rule
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 2, "a row of two cells in `{name}`: {l}");
            let set = cells[1]
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_owned)
                .collect();
            (cells[0].to_owned(), set)
        })
        .collect()
}

struct Metadata {
    /// Workspace crate -> its normal (not dev, not build) dependencies.
    normal: BTreeMap<String, BTreeSet<String>>,
}

fn metadata() -> Metadata {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("cargo metadata's JSON");
    let mut normal = BTreeMap::new();
    for package in json["packages"].as_array().expect("packages") {
        let name = package["name"].as_str().expect("a package name").to_owned();
        let deps = package["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().expect("a dependency name").to_owned())
            .collect();
        normal.insert(name, deps);
    }
    Metadata { normal }
}

fn doc() -> String {
    std::fs::read_to_string(root().join("docs/ARCHITECTURE.md")).expect("docs/ARCHITECTURE.md")
}

#[test]
fn the_crates_depend_on_each_other_as_the_architecture_says() {
    let stated = table(&doc(), "dependency-graph");
    let meta = metadata();
    let crates: BTreeSet<String> = stated.iter().map(|(c, _)| c.clone()).collect();
    let mut problems = Vec::new();

    let product: BTreeSet<&String> = meta
        .normal
        .keys()
        .filter(|n| n.as_str() != env!("CARGO_PKG_NAME"))
        .collect();
    for name in &product {
        if !crates.contains(*name) {
            problems.push(format!("{name} is in the workspace but not in the table"));
        }
    }
    let mut earlier = BTreeSet::new();
    for (name, deps) in &stated {
        let Some(actual) = meta.normal.get(name) else {
            problems.push(format!("{name} is in the table but not in the workspace"));
            continue;
        };
        let actual: BTreeSet<String> = actual.intersection(&crates).cloned().collect();
        for extra in actual.difference(deps) {
            problems.push(format!(
                "{name} depends on {extra}, which the table does not say"
            ));
        }
        for missing in deps.difference(&actual) {
            problems.push(format!(
                "the table says {name} depends on {missing}; its manifest does not"
            ));
        }
        for dep in deps {
            if !earlier.contains(dep) {
                problems.push(format!(
                    "{name} depends on {dep}, which is not listed before it (data flows one way)"
                ));
            }
        }
        earlier.insert(name.clone());
    }
    assert!(
        problems.is_empty(),
        "docs/ARCHITECTURE.md vs the manifests:\n{}",
        problems.join("\n")
    );
}

#[test]
fn outside_crates_stay_where_the_architecture_confines_them() {
    let confined = table(&doc(), "confined");
    assert!(!confined.is_empty(), "the confined table has rows");
    let meta = metadata();
    let mut problems = Vec::new();
    for (outside, allowed) in &confined {
        for (name, deps) in &meta.normal {
            if deps.contains(outside) && !allowed.contains(name) {
                problems.push(format!(
                    "{name} depends on {outside}, confined to {allowed:?}"
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_table_reader_reads_what_it_is_given() {
    // The checks above are only as good as the reader: a table it misread as
    // empty would let anything through.
    let text = "x\n<!-- t: begin -->\n| a | b |\n|---|---|\n| one | |\n| two | one, three |\n<!-- t: end -->\n";
    let rows = table(text, "t");
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0], ("one".to_owned(), BTreeSet::new()));
    assert_eq!(
        rows[1],
        (
            "two".to_owned(),
            ["one", "three"].iter().map(|s| s.to_string()).collect()
        )
    );
}
