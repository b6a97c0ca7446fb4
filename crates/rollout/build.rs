//! Records the git revision the crate is built from (shards and manifests name their generator).

use std::path::PathBuf;
use std::process::Command;

/// `git rev-parse ARGS`, trimmed, or `None` outside a git checkout.
fn rev_parse(args: &[&str]) -> Option<String> {
    let out = Command::new("git").arg("rev-parse").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8(out.stdout).ok()).flatten().map(|s| s.trim().to_string())
}

fn main() {
    let rev = rev_parse(&["HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=NLGOALS_GIT_REVISION={rev}");
    // Rebuild when HEAD moves (a checkout or a commit). Asked of git, so that a worktree, whose
    // HEAD is not at ../../.git, is followed too.
    let dirs =
        [rev_parse(&["--absolute-git-dir"]), rev_parse(&["--path-format=absolute", "--git-common-dir"])];
    for dir in dirs.into_iter().flatten() {
        for name in ["HEAD", "refs/heads", "packed-refs"] {
            let p = PathBuf::from(&dir).join(name);
            if p.exists() {
                println!("cargo:rerun-if-changed={}", p.display());
            }
        }
    }
}
