//! Every mesh in `shared/data` loads, with the counts of its README.
//!
//! The data is research data and stays outside the project: it is found through `PSI_DATA`
//! or `<CARGO_MANIFEST_DIR>/../../../shared/data`; without it the test passes with a message.

use psi_io::{FileKind, read_mesh};
use std::path::{Path, PathBuf};

/// `(set, meshes, vertices, faces)` rows of the README table.
fn readme_rows(dir: &Path) -> Vec<(String, usize, usize, String)> {
    let text = std::fs::read_to_string(dir.join("README.md")).unwrap();
    text.lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| set") && !l.starts_with("|---"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (
                cells[1].to_owned(),
                cells[2].parse().unwrap(),
                cells[3].parse().unwrap(),
                cells[4].to_owned(),
            )
        })
        .collect()
}

fn mesh_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && FileKind::from_path(p).is_some())
        .collect();
    files.sort();
    files
}

#[test]
fn every_shared_mesh_loads_with_its_readme_counts() {
    let Some(dir) = psi_testdata::dir() else {
        return;
    };
    let rows = readme_rows(&dir);
    assert!(rows.len() >= 26, "README table has {} rows", rows.len());
    let jobs: Vec<(String, PathBuf, usize, String)> = rows
        .iter()
        .flat_map(|(set, count, verts, faces)| {
            let files = mesh_files(&dir.join(set));
            // The README's count is a floor: ict-facekit-rig's row says 56 while the folder holds
            // the neutral and 57 targets (its SOURCE.txt lists them); every file must still load
            // with the row's vertex and face counts.
            assert!(
                files.len() >= *count,
                "{set}: {} mesh files, README says {count}",
                files.len()
            );
            files
                .into_iter()
                .map(|f| (set.clone(), f, *verts, faces.clone()))
                .collect::<Vec<_>>()
        })
        .collect();
    // Two threads: the machine has two cores.
    let (a, b) = jobs.split_at(jobs.len() / 2);
    std::thread::scope(|s| {
        for part in [a, b] {
            s.spawn(move || {
                for (set, file, verts, faces) in part {
                    let m = read_mesh(file).unwrap_or_else(|e| panic!("{e}"));
                    assert_eq!(m.mesh.vertex_count(), *verts, "{}", file.display());
                    match faces.strip_suffix(" polys") {
                        // ict-facekit: 548 triangles and 25836 quads, fanned into two each.
                        Some(polys) => {
                            assert_eq!(polys, "26384");
                            assert_eq!(m.mesh.face_count(), 548 + 2 * 25836);
                            assert!(
                                m.notes.iter().any(|n| n.starts_with("25836 polygons")),
                                "{:?}",
                                m.notes
                            );
                            let tc = m.attributes.texcoords.as_ref().unwrap();
                            assert_eq!(tc.len(), 28911);
                            assert!(tc.corners.iter().all(Option::is_some));
                            assert_eq!(
                                m.attributes
                                    .obj_statements
                                    .iter()
                                    .filter(|s| s.text.starts_with("usemtl"))
                                    .count(),
                                12
                            );
                        }
                        None => {
                            let faces: usize = faces.parse().unwrap();
                            assert_eq!(m.mesh.face_count(), faces, "{}", file.display());
                        }
                    }
                    if set.starts_with("dt-") && m.attributes.has_normals {
                        assert!(set.contains("poses"), "{set}");
                    }
                }
            });
        }
    });
}

#[test]
fn derived_head_is_the_fan_of_the_raw_quads() {
    let Some(dir) = psi_testdata::dir() else {
        return;
    };
    let raw = read_mesh(dir.join("ict-facekit/jawOpen.obj")).unwrap();
    let tri = read_mesh(dir.join("ict-facekit/derived-head-tri/jawOpen.obj")).unwrap();
    let n = tri.mesh.face_count();
    assert_eq!(&raw.mesh.faces()[..n], tri.mesh.faces());
    // The derived files print positions with six decimals.
    let worst = raw.mesh.positions()[..tri.mesh.vertex_count()]
        .iter()
        .zip(tri.mesh.positions())
        .map(|(a, b)| (*a - *b).abs().max_element())
        .fold(0.0, f64::max);
    assert!(worst <= 5e-6, "largest difference {worst}");
}
