//! Helpers shared by the test modules: starting a simulation from a case
//! text, editing a case text with a check that the edit took, and holding
//! `docs/verification.md` to the checks the tests run.

use sedem::case::Case;
use sedem::simulation::{RunOptions, Simulation};
use sedem::verify::Check;
use sedem::verify::page::{self, Group};

/// An empty scratch folder `sedem-<group>-<process id>-<name>` in the
/// system's temporary folder.
pub fn scratch(group: &str, name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sedem-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create the scratch folder");
    dir
}

/// The text of the shipped case `cases/<name>.toml` with, for each
/// `(start, line)` of `edits`, the lines that start with `start` replaced
/// by `line`. Panics if no line starts so.
pub fn shipped_case(name: &str, edits: &[(&str, String)]) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(format!("{name}.toml"));
    let mut text = std::fs::read_to_string(path).expect("the shipped case");
    for (start, line) in edits {
        assert!(text.lines().any(|l| l.starts_with(start)), "{name}: no line {start}");
        text = replace_lines(&text, start, line);
    }
    text
}

/// `text` with each line that starts with `start` replaced by `line`.
pub fn replace_lines(text: &str, start: &str, line: &str) -> String {
    text.lines().map(|l| if l.starts_with(start) { line } else { l }).collect::<Vec<_>>().join("\n") + "\n"
}

/// `text` with `line` in its `[output]` table (which it gets if it has none).
pub fn with_output_line(text: &str, line: &str) -> String {
    if text.contains("[output]") {
        text.replacen("[output]", &format!("[output]\n{line}"), 1)
    } else {
        format!("{text}\n[output]\n{line}\n")
    }
}

/// The simulation of the case `text`, with the default run options
/// (serial, the case's own step, coupling as the case says).
pub fn simulation(text: &str) -> Simulation {
    simulation_with(text, RunOptions::default())
}

/// The simulation of the case `text` with the run options `options`.
pub fn simulation_with(text: &str, options: RunOptions) -> Simulation {
    let case = Case::parse(text, "test").unwrap_or_else(|e| panic!("the test's case is refused: {e}"));
    Simulation::new(&case, options).unwrap_or_else(|e| panic!("the test's case does not start: {e}"))
}

/// `text` with every occurrence of `from` replaced by `to`. Panics if
/// `from` does not occur: an edit that matches nothing would leave the case
/// as it was and let the test check something else than it says.
#[track_caller]
pub fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "the case text has no `{from}` to replace with `{to}`:\n{text}");
    text.replace(from, to)
}

/// An edit whose pattern is missing stops the test that asked for it.
#[test]
#[should_panic(expected = "the case text has no `viscosity = 2.0`")]
fn an_edit_that_matches_nothing_panics() {
    edit("[fluid]\nviscosity = 1.0e-3\n", "viscosity = 2.0", "viscosity = 3.0");
}

/// An edit replaces every occurrence, as `str::replace` does.
#[test]
fn an_edit_replaces_every_occurrence() {
    assert_eq!(edit("a = 1\nb = 1\n", "= 1", "= 2"), "a = 2\nb = 2\n");
}

/// The text of `docs/verification.md`.
pub fn verification_page() -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(page::PATH);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// Asserts that the rows of `group` with the numbers of `checks` stand on
/// `docs/verification.md` as they are, so the page shows what the test
/// measured.
#[track_caller]
pub fn assert_on_verification_page(group: Group, checks: &[Check]) {
    let text = verification_page();
    for row in page::rows(group, checks) {
        assert!(
            text.lines().any(|line| line == row),
            "{} does not have this row (regenerate it: cargo run --release -- verify all --markdown > {}):\n{row}",
            page::PATH,
            page::PATH
        );
    }
}
