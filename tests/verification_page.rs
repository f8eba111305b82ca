//! `docs/verification.md` is the output of `sedem verify all --markdown`.
//! Running every verification takes under a minute, so this module holds
//! the page's static part to the generator: the text around the table, and
//! for every row its check, reference, tolerance, command and suite test.
//! The numbers are held by the suite tests that run the verifications
//! (each compares its rows with the page, `common::assert_on_verification_page`).

use crate::common::verification_page;
use sedem::case::Case;
use sedem::verify::column;
use sedem::verify::page::{self, Group};

/// The cells of a markdown table row.
fn cells(line: &str) -> Vec<&str> {
    let inner =
        line.strip_prefix("| ").and_then(|l| l.strip_suffix(" |")).unwrap_or_else(|| panic!("not a row: {line}"));
    inner.split(" | ").collect()
}

#[test]
fn verification_page_lists_every_check_with_its_reference_tolerance_and_command() {
    let text = verification_page();
    let intro = format!("{}\n{}", page::INTRO, page::HEADER);
    assert!(text.starts_with(&intro), "{} does not start with the generator's intro and header", page::PATH);
    assert!(text.ends_with(page::NOTES), "{} does not end with the generator's notes", page::PATH);
    let table = &text[intro.len()..text.len() - page::NOTES.len()];
    let rows: Vec<&str> = table.lines().collect();
    let entries: Vec<page::Entry> = Group::ALL.iter().flat_map(|g| g.entries()).collect();
    assert_eq!(rows.len(), entries.len(), "{} rows on the page, {} checks in the generator", rows.len(), entries.len());
    for (row, entry) in rows.iter().zip(&entries) {
        let cells = cells(row);
        assert_eq!(cells.len(), 9, "{row}");
        let [check, reference, tolerance, command, test] = page::static_cells(entry);
        for cell in [&check, &reference, &tolerance, &command, &test] {
            assert!(!cell.contains('|'), "a cell with a column separator: {cell}");
        }
        assert_eq!(
            [cells[0], cells[1], cells[5], cells[7], cells[8]],
            [check.as_str(), reference.as_str(), tolerance.as_str(), command.as_str(), test.as_str()],
            "the page's row differs from the generator's"
        );
        let expected = if entry.tolerance.is_some() { "pass" } else { "report" };
        assert_eq!(cells[6], expected, "{row}");
    }
}

/// The bounce's reported row names the default steps per collision: the
/// column case leaves `[run] steps_per_collision` to the default.
#[test]
fn the_bounce_reports_the_default_steps_per_collision() {
    let case = Case::parse(column::COLUMN_CASE, "column").expect("the shipped column");
    assert_eq!(case.file.run.steps_per_collision, column::DEFAULT_STEPS_PER_COLLISION);
}
