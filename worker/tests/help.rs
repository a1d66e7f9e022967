//! The binary starts, documents its flags and refuses a missing plan with exit code 2.

use std::process::Command;

#[test]
fn help_lists_the_flags_and_a_missing_plan_is_an_input_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_skyisles-worker")).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in ["--plan", "--island", "--resume"] {
        assert!(text.contains(flag), "--help lacks {flag}:\n{text}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_skyisles-worker"))
        .args(["--plan", "/nonexistent/plan.json", "--island", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/plan.json"));
}
