//! A launch's hold on its isolation: private files, one launch at a time, foreign roots and
//! segments refused, and a release that removes only what the launch made (live and dead processes
//! of another launch: `subscribers/tests/signals.rs`). Every test has a prefix and root of its own.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use iceoryx2::prelude::*;
use reachcast_shared_types::isolation::{Isolation, IsolationError, NODE_SEGMENT};
use reachcast_shared_types::messages::SensorFrame;
use reachcast_shared_types::transport::{TransportError, node, receiver, sender};

/// The uid of a user that is not this one, for the tests that need a second user (as root only).
const NOBODY: u32 = 65534;

fn is_root() -> bool {
    nix::unistd::geteuid().is_root()
}

/// The `/dev/shm` entries of a prefix (a test may scan; a launch never does).
fn segments(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

/// Every file below `dir`, folders included.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        out.push(entry.path());
        if entry.file_type().unwrap().is_dir() {
            walk(&entry.path(), out);
        }
    }
}

fn mode(path: &Path) -> u32 {
    std::fs::symlink_metadata(path).unwrap().mode() & 0o7777
}

#[test]
fn a_launch_makes_only_files_of_its_own_user_and_its_release_leaves_nothing() {
    let claim = Isolation::private("isomodes").claim().unwrap();
    let iso = claim.isolation().clone();
    let root = PathBuf::from(&iso.root);
    assert_eq!(mode(&root), 0o700);
    {
        let node = node::<ipc::Service>("modes", &iso).unwrap();
        let _tx = sender::<_, SensorFrame>(&node).unwrap();
        let _rx = receiver::<_, SensorFrame>(&node).unwrap();
        let me = nix::unistd::geteuid().as_raw();

        let shm = segments(&iso.prefix);
        assert!(shm.len() >= 5, "{shm:?}");
        assert!(shm.contains(&iso.node_segment()), "{shm:?}");
        for file in &shm {
            let meta = std::fs::metadata(file).unwrap();
            assert_eq!(meta.uid(), me, "{}", file.display());
            assert_eq!(
                mode(file) & 0o077,
                0,
                "{} is {:04o}",
                file.display(),
                mode(file)
            );
        }
        assert_eq!(mode(&iso.node_segment()), 0o600);

        let mut files = Vec::new();
        walk(&root, &mut files);
        assert!(files.len() > 1, "{files:?}");
        for file in files.iter().filter(|f| !f.is_dir()) {
            let meta = std::fs::symlink_metadata(file).unwrap();
            assert_eq!(meta.uid(), me, "{}", file.display());
            assert_eq!(
                mode(file) & 0o137,
                0,
                "{} is {:04o}",
                file.display(),
                mode(file)
            );
        }
    }
    let released = claim.release().unwrap();
    assert_eq!(released, Default::default());
    assert_eq!(segments(&iso.prefix), Vec::<PathBuf>::new());
    assert!(!root.exists(), "{} left behind", root.display());
}

#[test]
fn another_user_cannot_write_the_node_counter() {
    if !is_root() {
        eprintln!("skipped: needs root to act as a second user");
        return;
    }
    let claim = Isolation::private("isowrite").claim().unwrap();
    let iso = claim.isolation().clone();
    let first = node::<ipc::Service>("first", &iso).unwrap();
    let segment = iso.node_segment();
    let written = Command::new("sh")
        .arg("-c")
        .arg(format!("printf 0123456789abcdef > {}", segment.display()))
        .uid(NOBODY)
        .gid(NOBODY)
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(
        !written.success(),
        "uid {NOBODY} wrote into the node counter"
    );
    // Nodes are still created.
    node::<ipc::Service>("second", &iso).unwrap();
    drop(first);
    assert!(claim.release().unwrap().left.is_empty());
}

#[test]
fn a_root_of_another_user_or_with_a_wider_mode_is_refused() {
    let iso = Isolation::private("isoroot");
    let root = PathBuf::from(&iso.root);
    std::fs::create_dir_all(&root).unwrap();
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o777)).unwrap();
    let error = iso.claim().unwrap_err();
    assert!(
        matches!(error, IsolationError::UnsafeRoot { mode: 0o777, .. }),
        "{error}"
    );
    assert!(error.to_string().contains("mode 0777"), "{error}");
    if is_root() {
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::os::unix::fs::chown(&root, Some(NOBODY), Some(NOBODY)).unwrap();
        let error = iso.claim().unwrap_err();
        assert!(
            matches!(error, IsolationError::UnsafeRoot { uid: NOBODY, .. }),
            "{error}"
        );
    }
    // Nothing was made in the refused folder.
    assert_eq!(std::fs::read_dir(&root).unwrap().count(), 0);
    assert_eq!(segments(&iso.prefix), Vec::<PathBuf>::new());
    std::fs::remove_dir(&root).unwrap();

    let file = std::env::temp_dir().join(format!("reachcast-isofile-{}", std::process::id()));
    std::fs::write(&file, "not a folder").unwrap();
    let error = Isolation {
        prefix: iso.prefix.clone(),
        root: file.display().to_string(),
    }
    .claim()
    .unwrap_err();
    assert!(
        matches!(error, IsolationError::RootNotAFolder(_)),
        "{error}"
    );
    std::fs::remove_file(&file).unwrap();
}

#[test]
fn a_node_counter_another_user_made_is_refused_and_a_wide_one_of_ours_is_made_anew() {
    let iso = Isolation::private("isosegment");
    let segment = iso.node_segment();
    assert!(
        segment.ends_with(format!("{}{NODE_SEGMENT}", iso.prefix)),
        "{}",
        segment.display()
    );
    std::fs::write(&segment, [0u8; 16]).unwrap();
    std::fs::set_permissions(&segment, std::fs::Permissions::from_mode(0o666)).unwrap();
    if is_root() {
        std::os::unix::fs::chown(&segment, Some(NOBODY), Some(NOBODY)).unwrap();
        let error = iso.claim().unwrap_err();
        assert!(
            matches!(
                error,
                IsolationError::ForeignSegment {
                    uid: NOBODY,
                    mode: 0o666,
                    ..
                }
            ),
            "{error}"
        );
        assert!(
            error.to_string().contains(&*segment.to_string_lossy()),
            "{error}"
        );
        std::os::unix::fs::chown(&segment, Some(0), Some(0)).unwrap();
    }
    // Ours but writable by anyone (what an unpatched iceoryx2 makes): removed, and made anew 0600.
    let claim = iso.claim().unwrap();
    assert!(!segment.exists());
    let node = node::<ipc::Service>("anew", &iso).unwrap();
    assert_eq!(mode(&segment), 0o600);
    drop(node);
    assert!(claim.release().unwrap().left.is_empty());
    assert!(!segment.exists());
}

#[test]
fn a_second_claim_of_a_held_isolation_is_refused_until_the_first_is_released() {
    let iso = Isolation::private("isobusy");
    let first = iso.claim().unwrap();
    let error = iso.claim().unwrap_err();
    assert!(
        matches!(&error, IsolationError::Busy { pid, .. } if *pid == std::process::id().to_string()),
        "{error}"
    );
    assert!(error.to_string().contains("another launch"), "{error}");
    first.release().unwrap();
    iso.claim().unwrap().release().unwrap();
    assert!(!Path::new(&iso.root).exists());
}

#[test]
fn a_release_keeps_a_root_it_did_not_make_and_the_files_it_did_not_make() {
    let iso = Isolation::private("isokeep");
    let root = PathBuf::from(&iso.root);
    std::fs::create_dir_all(&root).unwrap();
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700)).unwrap();
    let keep = root.join("keep.txt");
    std::fs::write(&keep, "the user's").unwrap();
    let claim = iso.claim().unwrap();
    let node = node::<ipc::Service>("guest", &iso).unwrap();
    let _tx = sender::<_, SensorFrame>(&node).unwrap();
    drop((_tx, node));
    let released = claim.release().unwrap();
    assert_eq!(released.left, vec![keep.clone()]);
    assert_eq!(std::fs::read_to_string(&keep).unwrap(), "the user's");
    assert_eq!(segments(&iso.prefix), Vec::<PathBuf>::new());
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn prefixes_and_roots_that_could_reach_other_files_are_refused() {
    let root = Isolation::private("isonames").root;
    for prefix in ["", "a/b", "../x", ".hidden", "sp ace", &"x".repeat(65)] {
        let error = Isolation {
            prefix: prefix.into(),
            root: root.clone(),
        }
        .claim()
        .unwrap_err();
        assert!(
            matches!(error, IsolationError::Prefix(_)),
            "{prefix:?}: {error}"
        );
    }
    for root in ["", "relative/folder", "/", "/tmp/../etc"] {
        let error = Isolation {
            prefix: "rcnames_".into(),
            root: root.into(),
        }
        .claim()
        .unwrap_err();
        assert!(
            matches!(error, IsolationError::Root(_)),
            "{root:?}: {error}"
        );
    }
    // A process that is given such an isolation does not create a node either.
    let error = node::<ipc::Service>(
        "refused",
        &Isolation {
            prefix: "a/b".into(),
            root,
        },
    )
    .unwrap_err();
    assert!(
        matches!(error, TransportError::Isolation(IsolationError::Prefix(_))),
        "{error}"
    );
}
