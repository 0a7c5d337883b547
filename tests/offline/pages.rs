//! The pages stay a reference: `scripts/check_pages.py` checks that the README is at most
//! 200 lines, that `docs/` holds prose only, that every data file under `results/` is named
//! by its study's README, that relative links resolve, and that every `singulate` command
//! line in the pages parses with this build's binary (flags, config files and `--set` keys).

#[test]
fn the_pages_check_out() {
    let out = std::process::Command::new("python3")
        .args([
            "scripts/check_pages.py",
            "--bin",
            env!("CARGO_BIN_EXE_singulate"),
        ])
        .output()
        .expect("python3 runs");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("check_pages: ok"), "{text}");
}
