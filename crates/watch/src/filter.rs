//! Which file-system events matter: a pure function of the event's path and the plan.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use notify::EventKind;
use notify::event::{MetadataKind, ModifyKind};
use psi_config::{Plan, Selection};

/// The files a plan reads, and the folder it writes to: decides which paths of file-system
/// events are worth a regeneration.
///
/// A path matters when it is one of the files the plan reads, compared by exact path (the
/// events of a folder watch name `FOLDER/NAME`, and the plan's paths are absolute), unless it
/// looks like an editor's or psi's own temporary file ([`is_temporary`]) or lies inside the
/// output folder: psi writes there, and an input that is one of psi's outputs would regenerate
/// itself forever. The config file always matters, even when the output folder holds it
/// (`dir = "."`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Filter {
    config: PathBuf,
    inputs: BTreeSet<PathBuf>,
    extras: BTreeSet<PathBuf>,
    /// A rig's take: read with the config (it sets the frame count), compared row by row.
    take: Option<PathBuf>,
    output: PathBuf,
}

impl Filter {
    /// The filter of `plan`: its config, its models and edited mesh (the inputs), the vertex
    /// lists of its regions and the landmarks files of its fitted models (the extras) and its
    /// output folder.
    pub fn new(plan: &Plan) -> Self {
        let inputs = plan.input_files().into_iter().map(|f| f.path).collect();
        let extras = plan
            .regions
            .iter()
            .filter_map(|r| match &r.selection {
                Selection::Vertices(path) => Some(path.clone()),
                _ => None,
            })
            .chain(
                plan.models
                    .iter()
                    .filter_map(|m| m.fit.as_ref().map(|f| f.landmarks.clone())),
            )
            .collect();
        let take = plan.sequence.curves().map(|c| c.take.path().to_path_buf());
        Self {
            config: plan.config_path.clone(),
            inputs,
            extras,
            take,
            output: plan.output.dir.clone(),
        }
    }

    /// True for a file whose change means reading the config again: the config, and a rig's
    /// take (the plan holds its row count and column mapping; the session then regenerates
    /// the frames whose rows changed).
    pub fn reloads(&self, path: &Path) -> bool {
        path == self.config || self.take.as_deref() == Some(path)
    }

    /// True when an event about `path` should lead to a regeneration.
    pub fn matters(&self, path: &Path) -> bool {
        if path == self.config {
            return true;
        }
        if is_temporary(path) || path.starts_with(&self.output) {
            return false;
        }
        self.inputs.contains(path)
            || self.extras.contains(path)
            || self.take.as_deref() == Some(path)
    }

    /// True for a file the plan reads besides its meshes and config (a region's vertex list, a
    /// landmarks file),
    /// whose change the pipeline's update does not see by itself.
    pub fn is_extra(&self, path: &Path) -> bool {
        self.extras.contains(path)
    }

    /// Every file watched: the config, the inputs and the extras.
    pub fn files(&self) -> impl Iterator<Item = &Path> {
        std::iter::once(self.config.as_path())
            .chain(self.inputs.iter().map(PathBuf::as_path))
            .chain(self.extras.iter().map(PathBuf::as_path))
            .chain(self.take.as_deref())
            .filter(|p| self.matters(p))
    }

    /// The folders to watch: those holding a watched file. Folders, not files: editors save by
    /// writing a new file and renaming it over the old one, which ends a watch on the file.
    pub fn folders(&self) -> BTreeSet<PathBuf> {
        self.files()
            .filter_map(|p| p.parent().map(Path::to_path_buf))
            .collect()
    }

    /// Files the plan reads that lie inside the output folder, whose changes are ignored.
    pub fn ignored(&self) -> Vec<&Path> {
        self.inputs
            .iter()
            .chain(&self.extras)
            .filter(|p| p.starts_with(&self.output))
            .map(PathBuf::as_path)
            .collect()
    }
}

/// True when an event of this kind may mean new content. Opening, reading and closing a file
/// (which psi does to every input at every generation) and metadata changes other than the
/// modification time (permissions, a `touch`) do not; the polling watcher reports new content
/// as a new modification time.
pub fn changes_content(kind: &EventKind) -> bool {
    match kind {
        EventKind::Access(_) => false,
        EventKind::Modify(ModifyKind::Metadata(m)) => *m == MetadataKind::WriteTime,
        _ => true,
    }
}

/// True when the file name of `path` is that of a temporary file: an editor's (`*.swp`,
/// `*.swx`, `*~`, `*.tmp`, `.#*`, vim's probe file `4913`) or psi's own atomic writer's
/// (`.NAME.XXXXXX.tmp`, see `psi_io::write_atomic`).
pub fn is_temporary(path: &Path) -> bool {
    let Some(name) = path.file_name() else {
        return false;
    };
    let name = name.to_string_lossy();
    name == "4913"
        || name.starts_with(".#")
        || name.ends_with('~')
        || [".swp", ".swx", ".tmp"].iter().any(|s| name.ends_with(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter() -> Filter {
        Filter {
            config: PathBuf::from("/p/run.toml"),
            inputs: ["/p/a.ply", "/p/meshes/b.obj", "/p/out/frames/0004.ply"]
                .into_iter()
                .map(PathBuf::from)
                .collect(),
            extras: [PathBuf::from("/q/arm.txt")].into_iter().collect(),
            take: None,
            output: PathBuf::from("/p/out"),
        }
    }

    #[test]
    fn a_rig_take_matters_and_reloads_the_config() {
        let f = Filter {
            take: Some(PathBuf::from("/p/takes/take.csv")),
            ..filter()
        };
        let take = Path::new("/p/takes/take.csv");
        assert!(f.matters(take) && f.reloads(take));
        assert!(f.reloads(Path::new("/p/run.toml")));
        assert!(!f.reloads(Path::new("/p/a.ply")));
        assert!(f.folders().contains(Path::new("/p/takes")));
    }

    #[test]
    fn paths_that_matter() {
        let f = filter();
        let table = [
            // The config and every input, by exact path.
            ("/p/run.toml", true),
            ("/p/a.ply", true),
            ("/p/meshes/b.obj", true),
            ("/q/arm.txt", true),
            // Other files in the watched folders.
            ("/p/c.ply", false),
            ("/p/a.ply.bak", false),
            ("/p/A.ply", false),
            ("/p", false),
            ("/p/meshes", false),
            // Editors' temporary files.
            ("/p/.a.ply.swp", false),
            ("/p/.a.ply.swx", false),
            ("/p/a.ply~", false),
            ("/p/a.ply.tmp", false),
            ("/p/4913", false),
            ("/p/.#a.ply", false),
            // psi's own atomic writer.
            ("/p/.a.ply.Xy12Zq.tmp", false),
            ("/p/out/.manifest.json.a1b2c3.tmp", false),
            // psi's outputs, even one the plan reads.
            ("/p/out/manifest.json", false),
            ("/p/out/frames/0004.ply", false),
            ("/p/out", false),
        ];
        for (path, expected) in table {
            assert_eq!(f.matters(Path::new(path)), expected, "{path}");
        }
    }

    #[test]
    fn kinds_that_change_content() {
        use notify::event::{
            AccessKind, AccessMode, CreateKind, DataChange, RemoveKind, RenameMode,
        };
        let table = [
            (EventKind::Create(CreateKind::File), true),
            (EventKind::Remove(RemoveKind::File), true),
            (EventKind::Modify(ModifyKind::Data(DataChange::Any)), true),
            (EventKind::Modify(ModifyKind::Name(RenameMode::Both)), true),
            (EventKind::Modify(ModifyKind::Name(RenameMode::To)), true),
            (EventKind::Modify(ModifyKind::Any), true),
            (EventKind::Any, true),
            // The polling watcher's report of a new modification time.
            (
                EventKind::Modify(ModifyKind::Metadata(MetadataKind::WriteTime)),
                true,
            ),
            // psi reading its inputs, a chmod, a touch.
            (EventKind::Access(AccessKind::Open(AccessMode::Any)), false),
            (
                EventKind::Access(AccessKind::Close(AccessMode::Read)),
                false,
            ),
            (
                EventKind::Access(AccessKind::Close(AccessMode::Write)),
                false,
            ),
            (
                EventKind::Modify(ModifyKind::Metadata(MetadataKind::Any)),
                false,
            ),
            (
                EventKind::Modify(ModifyKind::Metadata(MetadataKind::Permissions)),
                false,
            ),
        ];
        for (kind, expected) in table {
            assert_eq!(changes_content(&kind), expected, "{kind:?}");
        }
    }

    #[test]
    fn temporary_names() {
        let table = [
            ("a.swp", true),
            (".a.ply.swp", true),
            ("a.ply~", true),
            ("~a.ply", false),
            ("x.tmp", true),
            (".a.ply.k3J9aZ.tmp", true),
            ("4913", true),
            ("49130", false),
            (".#a.ply", true),
            ("#a.ply#", false),
            (".hidden.ply", false),
            ("a.ply", false),
            ("tmp.ply", false),
        ];
        for (name, expected) in table {
            assert_eq!(is_temporary(Path::new(name)), expected, "{name}");
            assert_eq!(
                is_temporary(&Path::new("/some/folder").join(name)),
                expected,
                "/some/folder/{name}"
            );
        }
    }

    #[test]
    fn folders_and_ignored_inputs() {
        let f = filter();
        let folders: Vec<_> = f.folders().into_iter().collect();
        assert_eq!(
            folders,
            ["/p", "/p/meshes", "/q"].map(PathBuf::from).to_vec()
        );
        assert_eq!(f.ignored(), vec![Path::new("/p/out/frames/0004.ply")]);
        assert!(f.is_extra(Path::new("/q/arm.txt")));
        assert!(!f.is_extra(Path::new("/p/a.ply")));
    }

    #[test]
    fn the_config_matters_inside_the_output_folder() {
        let f = Filter {
            output: PathBuf::from("/p"),
            ..filter()
        };
        assert!(f.matters(Path::new("/p/run.toml")));
        assert!(!f.matters(Path::new("/p/a.ply")));
        assert_eq!(
            f.folders().into_iter().collect::<Vec<_>>(),
            [PathBuf::from("/p"), PathBuf::from("/q")]
        );
    }
}
