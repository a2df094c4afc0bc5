//! Records the git commit the binary is built from (`SPRINGBENCH_COMMIT`, read by
//! `springbench suite` for its machine header); `unknown` outside a git checkout.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string()).filter(|s| !s.is_empty())
}

fn main() {
    let commit = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=SPRINGBENCH_COMMIT={commit}");
    // Rebuilt when HEAD moves: HEAD itself (a branch switch) and the branch it names (a commit).
    for path in ["HEAD", "refs/heads"] {
        if let Some(p) = git(&["rev-parse", "--git-path", path]) {
            let p = std::path::Path::new(&p);
            let p = if p.is_absolute() {
                p.to_path_buf()
            } else {
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
            };
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
        // A loose ref file, else the packed refs (a missing path would rerun every build).
        for name in [branch.as_str(), "packed-refs"] {
            if let Some(p) = git(&["rev-parse", "--git-path", name]) {
                let p = std::path::Path::new(&p);
                let p = if p.is_absolute() {
                    p.to_path_buf()
                } else {
                    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
                };
                if p.exists() {
                    println!("cargo:rerun-if-changed={}", p.display());
                    break;
                }
            }
        }
    }
}
