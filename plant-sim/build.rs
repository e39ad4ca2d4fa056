//! Records the git commit the binary was built from (when the source is a git
//! checkout and `git` is on PATH) for the provenance block of every JSON output.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_default();
    // `git diff` reads the index without rewriting it (`git status` refreshes it,
    // which would make the index look changed and rebuild plant-sim every time).
    let dirty = git(&["diff", "--no-ext-diff", "--name-only", "HEAD"]).map(|s| if s.is_empty() { "0" } else { "1" }).unwrap_or_default();
    println!("cargo:rustc-env=PLANT_SIM_GIT_COMMIT={commit}");
    println!("cargo:rustc-env=PLANT_SIM_GIT_DIRTY={dirty}");
    // Rebuild when HEAD moves (a commit, a checkout). Not on index changes: the
    // dirty flag is as of the last build of this crate.
    let mut watch = vec!["HEAD".to_string()];
    watch.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for f in watch {
        if let Some(p) = git(&["rev-parse", "--path-format=absolute", "--git-path", &f]) {
            println!("cargo:rerun-if-changed={p}");
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
