//! The published reports: the seed's reproduction (`docs/reproduction/`, the full profile
//! of `deploy/experiments/*.toml`) and the keep-out experiments (`docs/keepout/`, of
//! `deploy/experiments/keepout/*.toml`), each REPORT.md and its figures committed so a
//! reader sees the results without the compute. A report must cover every experiment of
//! its folder completely: a section per experiment, no missing run, a full row per swept
//! value in every table, and every figure it shows.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace").to_path_buf()
}

/// One experiment file's id, swept values and figure ids.
struct Definition {
    id: String,
    points: usize,
    plots: Vec<String>,
}

fn definitions(folder: &str) -> Vec<Definition> {
    let dir = root().join(folder);
    let mut found: Vec<Definition> = std::fs::read_dir(&dir)
        .expect("deploy/experiments")
        .map(|e| e.expect("an entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml") && p.file_name().is_some_and(|n| n != "all.toml"))
        .map(|p| {
            let table: toml::Table = std::fs::read_to_string(&p).expect("readable").parse().expect("valid TOML");
            let id = table["id"].as_str().expect("an id").to_string();
            let points = table["sweep"]["values"].as_array().expect("swept values").len();
            let plots = table["plot"]
                .as_array()
                .expect("plots")
                .iter()
                .map(|p| p["id"].as_str().expect("a plot id").to_string())
                .collect();
            Definition { id, points, plots }
        })
        .collect();
    found.sort_by(|a, b| a.id.cmp(&b.id));
    found
}

/// The report's section of experiment `id`: from `## id:` to the next `## `.
fn section<'a>(report: &'a str, id: &str) -> Option<&'a str> {
    let start = report.find(&format!("\n## {id}:"))? + 1;
    let rest = &report[start..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |e| e + 3);
    Some(&rest[..end])
}

/// The markdown tables of a section: each a list of rows, each a list of cells (the
/// header first, the separator row left out).
fn tables(section: &str) -> Vec<Vec<Vec<String>>> {
    let mut tables = Vec::new();
    let mut current: Vec<Vec<String>> = Vec::new();
    for line in section.lines().chain(std::iter::once("")) {
        if line.starts_with('|') {
            if !line.starts_with("|---") {
                current.push(line.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect());
            }
        } else if !current.is_empty() {
            tables.push(std::mem::take(&mut current));
        }
    }
    tables
}

/// Checks the report in `published` against the experiments of `experiments`: at least
/// `at_least` of them, each judging its claims under `claims`.
fn covers_every_figure_completely(published: &str, experiments: &str, at_least: usize, claims: &str) {
    let dir = root().join(published);
    let report = std::fs::read_to_string(dir.join("REPORT.md")).expect("the published REPORT.md");
    let about = std::fs::read_to_string(dir.join("README.md")).expect("the published README.md");
    for fact in ["Date:", "Machine:", "Command:", "Wall time:"] {
        assert!(about.contains(fact), "{published}/README.md states {fact}");
    }
    assert!(!report.contains("runs are missing"), "the published report has every run");
    let definitions = definitions(experiments);
    assert!(definitions.len() >= at_least, "{experiments}: at least {at_least} experiments");
    for d in &definitions {
        let s = section(&report, &d.id).unwrap_or_else(|| panic!("{published}/REPORT.md has no section for {}", d.id));
        for plot in &d.plots {
            let image = format!("{}/{plot}.png", d.id);
            assert!(s.contains(&format!("({image})")), "{}: the section shows {image}", d.id);
            let file = dir.join(&image);
            let bytes = std::fs::read(&file).unwrap_or_else(|_| panic!("{} is committed", file.display()));
            assert!(bytes.starts_with(b"\x89PNG"), "{} is a PNG", file.display());
        }
        let tables = tables(s);
        assert!(!tables.is_empty(), "{}: at least one table", d.id);
        for t in &tables {
            let (header, rows) = t.split_first().expect("a header");
            assert_eq!(rows.len(), d.points, "{}: a row per swept value in the table {:?}", d.id, header);
            for row in rows {
                assert_eq!(row.len(), header.len(), "{}: a full row {row:?}", d.id);
                assert!(row.iter().all(|c| !c.is_empty() && c != "—"), "{}: every cell has a value: {row:?}", d.id);
            }
        }
        assert!(s.contains(claims) || d.id == "fig5", "{}: the claims are judged", d.id);
        assert!(!s.contains("**not tested**"), "{}: every claim is tested", d.id);
    }
}

#[test]
fn the_committed_reproduction_covers_every_figure_completely() {
    covers_every_figure_completely("docs/reproduction", "deploy/experiments", 6, "Claims of the seed:");
}

#[test]
fn the_committed_keep_out_report_covers_every_experiment_completely() {
    covers_every_figure_completely("docs/keepout", "deploy/experiments/keepout", 3, "Claims (not in the seed):");
}

#[test]
fn the_table_reader_finds_rows_and_empty_cells() {
    let text =
        "\n## figX: t\n\n| a | b |\n|---|---|\n| 1 | — |\n| 2 | 3 |\n\nprose\n\n| c |\n|---|\n| 4 |\n## figY: u\n";
    let s = section(text, "figX").expect("the section");
    assert!(!s.contains("figY"));
    let t = tables(s);
    assert_eq!(t.len(), 2);
    assert_eq!(t[0], vec![vec!["a", "b"], vec!["1", "—"], vec!["2", "3"]]);
    assert_eq!(t[1], vec![vec!["c"], vec!["4"]]);
    assert!(section(text, "figZ").is_none());
}
