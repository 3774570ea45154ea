//! Paths as a plan holds and prints them: absolute, without `.` and `..`.

use std::path::{Component, Path, PathBuf};

/// `path` made absolute (against the working directory) with `.` dropped and each `..`
/// applied to the folder before it, unless that folder is a symbolic link (where `..` leads
/// elsewhere than lexically; it stays then). Names the same file as `path`:
/// `/work/configs/../out/heads` becomes `/work/out/heads`.
pub fn normalized(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut out = PathBuf::new();
    for part in absolute.components() {
        match part {
            Component::CurDir => {}
            Component::ParentDir => {
                let is_link = std::fs::symlink_metadata(&out).is_ok_and(|m| m.is_symlink());
                let poppable = matches!(out.components().next_back(), Some(Component::Normal(_)));
                if poppable && !is_link {
                    out.pop();
                } else {
                    out.push("..");
                }
            }
            other => out.push(other),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dots_are_applied_except_after_links() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        std::fs::create_dir_all(root.join("configs")).unwrap();
        assert_eq!(
            normalized(&root.join("configs/../out/./heads")),
            root.join("out/heads")
        );
        assert_eq!(
            normalized(&root.join("a/b/../../c")),
            root.join("c"),
            "folders that do not exist yet too"
        );
        #[cfg(unix)]
        {
            std::fs::create_dir_all(root.join("real/deep")).unwrap();
            std::os::unix::fs::symlink(root.join("real/deep"), root.join("link")).unwrap();
            assert_eq!(normalized(&root.join("link/../x")), root.join("link/../x"));
        }
    }
}
