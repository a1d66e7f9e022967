//! The binary starts and lists its subcommands.

use std::process::Command;

#[test]
fn help_lists_the_subcommands() {
    let out = Command::new(env!("CARGO_BIN_EXE_skyisles")).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for sub in ["scenario", "evaluate"] {
        assert!(text.contains(sub), "--help lacks {sub}:\n{text}");
    }
}
