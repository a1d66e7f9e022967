//! The published reproduction (`docs/reproduction/`): the full profile's REPORT.md and
//! figures, committed so a reader sees the results without the compute. The report must
//! cover every experiment of `deploy/experiments/` completely: a section per experiment,
//! no missing run, a full row per swept value in every table, and every figure it shows.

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

fn definitions() -> Vec<Definition> {
    let dir = root().join("deploy/experiments");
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

#[test]
fn the_committed_reproduction_covers_every_figure_completely() {
    let dir = root().join("docs/reproduction");
    let report = std::fs::read_to_string(dir.join("REPORT.md")).expect("docs/reproduction/REPORT.md");
    let about = std::fs::read_to_string(dir.join("README.md")).expect("docs/reproduction/README.md");
    for fact in ["Date:", "Machine:", "Command:", "Wall time:"] {
        assert!(about.contains(fact), "docs/reproduction/README.md states {fact}");
    }
    assert!(!report.contains("runs are missing"), "the published report has every run");
    let definitions = definitions();
    assert!(definitions.len() >= 6, "the six figures of the seed");
    for d in &definitions {
        let s = section(&report, &d.id).unwrap_or_else(|| panic!("REPORT.md has no section for {}", d.id));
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
        assert!(s.contains("Claims of the seed") || d.id == "fig5", "{}: the claims are judged", d.id);
        assert!(!s.contains("**not tested**"), "{}: every claim is tested", d.id);
    }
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
