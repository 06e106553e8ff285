//! Snapshot (HDF5) and series (XDMF) output: exact round trips, the on-disk layout, clear errors on
//! bad files, and atomic writes.

use hdf5_metno as hdf5;
use plumesph::output::snapshot::{read_snapshot, read_snapshot_header, write_snapshot};
use plumesph::output::xdmf::{entry_for, scan_series, write_xdmf};
use plumesph::output::{Field, Snapshot};
use std::path::{Path, PathBuf};

/// A fresh, empty directory for one test (no tempfile crate in the dependencies).
fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plumesph-output-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Awkward values on purpose: signed zero, subnormals, extremes, infinities, a NaN with a payload.
fn value(i: usize) -> f64 {
    const SPECIAL: [f64; 8] = [-0.0, 5e-324, f64::MIN_POSITIVE, f64::MAX, -1e-300, f64::INFINITY, 0.1, -7.25];
    match i % 11 {
        0..8 => SPECIAL[i % 11],
        8 => f64::from_bits(0x7ff8_0000_dead_beef),
        _ => (i as f64).sqrt() * 1.000_000_000_000_1,
    }
}

fn snapshot(dimension: usize, n: usize, step: u64, time: f64) -> Snapshot {
    let mut k = 0;
    let mut field = |name: &str, components: usize| {
        let data = (k..k + n * components).map(value).collect();
        k += n * components;
        Field { name: name.to_string(), components, data }
    };
    let fields = vec![
        field("position", dimension),
        field("velocity", dimension),
        field("density", 1),
        field("pressure", 1),
        field("mass", 1),
        field("acceleration", dimension),
        field("density_rate", 1),
        // Extra fields come back alphabetically after the standard ones.
        field("color", 1),
        field("vorticity", if dimension == 2 { 1 } else { 3 }),
    ];
    // Longer than HDF5's 64 KiB limit on compact attributes, and not ASCII.
    let scene = format!("# plume scène, ρ₀ = 1000 kg/m³\n{}", "[fluid]\nrho0 = 1000.0\n".repeat(5000));
    Snapshot {
        dimension,
        time,
        step,
        scene,
        scene_file: "plume scène.toml".into(),
        fields,
        kind: (0..n).map(|i| (i % 3 == 0) as u8).collect(),
        id: (0..n as u64).map(|i| i * 0x1_0000_0001 + u64::MAX / 2).collect(),
        counters: vec![("injected".into(), 7), ("next_id".into(), u64::MAX - 1)],
        cell_starts: vec![0, 3, 3, n as u32],
    }
}

/// Bit-exact equality (`==` on f64 would fail on NaN and accept -0.0 for 0.0).
fn assert_same(a: &Snapshot, b: &Snapshot) {
    assert_eq!((a.dimension, a.time.to_bits(), a.step), (b.dimension, b.time.to_bits(), b.step));
    assert!(a.scene == b.scene, "scene text differs");
    assert_eq!(a.scene_file, b.scene_file);
    assert_eq!(a.kind, b.kind);
    assert_eq!(a.id, b.id);
    let names = |s: &Snapshot| s.fields.iter().map(|f| (f.name.clone(), f.components)).collect::<Vec<_>>();
    assert_eq!(names(a), names(b));
    for (fa, fb) in a.fields.iter().zip(&b.fields) {
        let bits = |f: &Field| f.data.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert!(bits(fa) == bits(fb), "field {} differs", fa.name);
    }
}

fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "temporary file {name} left behind");
    }
}

fn error_text(r: anyhow::Result<impl std::fmt::Debug>) -> String {
    format!("{:#}", r.expect_err("expected an error"))
}

#[test]
fn round_trip_2d_and_3d_is_bit_exact() {
    let dir = test_dir("round-trip");
    for (dimension, n) in [(2, 37), (3, 101), (3, 0)] {
        let s = snapshot(dimension, n, 1234 + n as u64, 0.1 * dimension as f64);
        let path = dir.join(format!("snap_{dimension}d_{n}.h5"));
        write_snapshot(&path, &s).unwrap();
        let back = read_snapshot(&path).unwrap();
        assert_same(&s, &back);
        let (time, step, dim, count) = read_snapshot_header(&path).unwrap();
        assert_eq!((time.to_bits(), step, dim, count), (s.time.to_bits(), s.step, dimension, n));
        // Rewriting the same path replaces it whole.
        let s2 = snapshot(dimension, n + 1, 7, 2.5);
        write_snapshot(&path, &s2).unwrap();
        assert_same(&s2, &read_snapshot(&path).unwrap());
    }
    no_temp_files(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fields_read_back_in_canonical_order() {
    let dir = test_dir("order");
    let mut s = snapshot(2, 5, 0, 0.0);
    s.fields.reverse();
    let path = dir.join("snap_00000000.h5");
    write_snapshot(&path, &s).unwrap();
    let names: Vec<String> = read_snapshot(&path).unwrap().fields.into_iter().map(|f| f.name).collect();
    let expected =
        ["position", "velocity", "density", "pressure", "mass", "acceleration", "density_rate", "color", "vorticity"];
    assert_eq!(names, expected);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn h5dump_shows_the_layout() {
    let dir = test_dir("h5dump");
    let s = snapshot(3, 4, 42, 1.5);
    let path = dir.join("snap_00000042.h5");
    write_snapshot(&path, &s).unwrap();
    let out = match std::process::Command::new("h5dump").arg("-H").arg(&path).output() {
        Ok(out) => out,
        Err(e) => {
            println!("h5dump not available ({e}): layout check did not run");
            return;
        }
    };
    assert!(out.status.success(), "h5dump failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    for want in [
        "DATASET \"position\"",
        "DATASPACE  SIMPLE { ( 4, 3 ) / ( 4, 3 ) }",
        "DATASET \"density\"",
        "DATASPACE  SIMPLE { ( 4 ) / ( 4 ) }",
        "DATASET \"kind\"",
        "H5T_STD_U8LE",
        "DATASET \"id\"",
        "H5T_STD_U64LE",
        "H5T_IEEE_F64LE",
        "ATTRIBUTE \"scene\"",
        "STRSIZE H5T_VARIABLE",
        "CSET H5T_CSET_UTF8",
        "ATTRIBUTE \"format\"",
        "ATTRIBUTE \"time\"",
        "ATTRIBUTE \"step\"",
        "ATTRIBUTE \"dimension\"",
        "ATTRIBUTE \"particle_count\"",
    ] {
        assert!(text.contains(want), "h5dump -H lacks {want:?}:\n{text}");
    }
    let out = std::process::Command::new("h5dump").args(["-a", "format"]).arg(&path).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"plumesph-snapshot-1\""));
    let out = std::process::Command::new("h5dump").args(["-a", "scene"]).arg(&path).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("rho0 = 1000.0"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_files_give_errors_naming_the_file() {
    let dir = test_dir("bad");
    let good = dir.join("snap_00000001.h5");
    write_snapshot(&good, &snapshot(2, 200, 1, 0.5)).unwrap();
    let bytes = std::fs::read(&good).unwrap();

    let missing = dir.join("snap_missing.h5");
    let e = error_text(read_snapshot(&missing));
    assert!(e.contains("snap_missing.h5") && e.contains("No such file"), "{e}");
    assert!(error_text(read_snapshot_header(&missing)).contains("snap_missing.h5"));

    let truncated = dir.join("truncated.h5");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let e = error_text(read_snapshot(&truncated));
    assert!(e.contains("truncated.h5"), "{e}");

    let garbage = dir.join("garbage.h5");
    std::fs::write(&garbage, "this is not HDF5\n".repeat(100)).unwrap();
    let e = error_text(read_snapshot(&garbage));
    assert!(e.contains("garbage.h5") && e.contains("not an HDF5 file"), "{e}");

    // Damage in the middle of the data: every byte flipped must give an error or a clean read, never a panic.
    let flipped = dir.join("flipped.h5");
    for at in (0..bytes.len()).step_by(97) {
        let mut b = bytes.clone();
        b[at] ^= 0xff;
        std::fs::write(&flipped, &b).unwrap();
        if let Err(e) = read_snapshot(&flipped) {
            assert!(format!("{e:#}").contains("flipped.h5"));
        }
    }

    let wrong_format = dir.join("wrong_format.h5");
    {
        let f = hdf5::File::create(&wrong_format).unwrap();
        let v: hdf5::types::VarLenUnicode = "someone-else-1".parse().unwrap();
        f.new_attr::<hdf5::types::VarLenUnicode>().create("format").unwrap().write_scalar(&v).unwrap();
    }
    let e = error_text(read_snapshot(&wrong_format));
    assert!(e.contains("wrong_format.h5") && e.contains("someone-else-1"), "{e}");

    let no_id = dir.join("no_id.h5");
    std::fs::write(&no_id, &bytes).unwrap();
    hdf5::File::open_rw(&no_id).unwrap().unlink("id").unwrap();
    let e = error_text(read_snapshot(&no_id));
    assert!(e.contains("no_id.h5") && e.contains("missing dataset `id`"), "{e}");

    let short = dir.join("short.h5");
    std::fs::write(&short, &bytes).unwrap();
    {
        let f = hdf5::File::open_rw(&short).unwrap();
        f.unlink("density").unwrap();
        f.new_dataset::<f64>().shape(3).create("density").unwrap().write_raw(&[1.0, 2.0, 3.0]).unwrap();
    }
    let e = error_text(read_snapshot(&short));
    assert!(e.contains("short.h5") && e.contains("density"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn failed_write_keeps_the_previous_file() {
    let dir = test_dir("atomic");
    let path = dir.join("snap_00000003.h5");
    let good = snapshot(2, 10, 3, 0.3);
    write_snapshot(&path, &good).unwrap();
    let mut bad = snapshot(2, 10, 4, 0.4);
    bad.fields[2].data.pop();
    let e = error_text(write_snapshot(&path, &bad));
    assert!(e.contains("snap_00000003.h5") && e.contains("density"), "{e}");
    assert_same(&good, &read_snapshot(&path).unwrap());
    let e = error_text(write_snapshot(&dir.join("no/such/dir/snap.h5"), &good));
    assert!(e.contains("snap.h5"), "{e}");
    no_temp_files(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Checks that tags nest and close properly: enough XML for a file we write ourselves.
fn assert_balanced_xml(text: &str) {
    let mut stack = Vec::new();
    let mut rest = text;
    while let Some(start) = rest.find('<') {
        let end = start + rest[start..].find('>').expect("unclosed tag");
        let tag = &rest[start + 1..end];
        rest = &rest[end + 1..];
        if tag.starts_with('?') || tag.starts_with('!') || tag.ends_with('/') {
            continue;
        }
        let name = tag.trim_start_matches('/').split_whitespace().next().unwrap();
        if tag.starts_with('/') {
            assert_eq!(stack.pop(), Some(name), "mismatched </{name}>");
        } else {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed elements: {stack:?}");
}

#[test]
fn xdmf_series_of_two_snapshots() {
    for dimension in [2, 3] {
        let dir = test_dir(&format!("xdmf{dimension}"));
        let (a, b) = (snapshot(dimension, 8, 0, 0.0), snapshot(dimension, 9, 10, 0.125));
        write_snapshot(&dir.join("snap_00000010.h5"), &b).unwrap();
        write_snapshot(&dir.join("snap_00000000.h5"), &a).unwrap();
        // Neither a left-over temporary file nor an unrelated one joins the series.
        std::fs::write(dir.join(".snap_00000020.tmp.h5"), "half written").unwrap();
        std::fs::write(dir.join("notes.txt"), "x").unwrap();

        let series = scan_series(&dir, None).unwrap();
        assert_eq!(series, vec![entry_for("snap_00000000.h5", &a), entry_for("snap_00000010.h5", &b)]);
        assert_eq!(scan_series(&dir, Some(9)).unwrap(), series[..1]);
        std::fs::remove_file(dir.join(".snap_00000020.tmp.h5")).unwrap();

        let xdmf = dir.join("series.xdmf");
        write_xdmf(&xdmf, &series).unwrap();
        let text = std::fs::read_to_string(&xdmf).unwrap();
        assert_balanced_xml(&text);
        let geometry = if dimension == 2 { "\"XY\"" } else { "\"XYZ\"" };
        for want in [
            "<Xdmf Version=\"3.0\">",
            "GridType=\"Collection\" CollectionType=\"Temporal\"",
            "<Time Value=\"0.0\"/>",
            "<Time Value=\"0.125\"/>",
            "TopologyType=\"Polyvertex\" NumberOfElements=\"9\"",
            geometry,
            &format!("Dimensions=\"9 {dimension}\" NumberType=\"Float\" Precision=\"8\">snap_00000010.h5:/position<"),
            "snap_00000000.h5:/position",
            "<Attribute Name=\"velocity\" AttributeType=\"Vector\"",
            "Dimensions=\"8\" NumberType=\"Float\" Precision=\"8\">snap_00000000.h5:/density<",
            "NumberType=\"UChar\" Precision=\"1\">snap_00000010.h5:/kind<",
            "NumberType=\"UInt\" Precision=\"8\">snap_00000010.h5:/id<",
        ] {
            assert!(text.contains(want), "series.xdmf lacks {want:?}:\n{text}");
        }
        assert_eq!(text.matches("<Attribute ").count(), 2 * 10, "8 fields besides position, kind and id, twice");
        assert!(!text.contains("Name=\"position\""), "position is the geometry, not an attribute");
        no_temp_files(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// `s` cut into parts of `sizes` particles, each with its cell starts counted from its first particle
/// (as each rank of a run holds them) and its own share of the counters.
fn split(s: &Snapshot, sizes: &[usize], starts: &[Vec<u32>]) -> Vec<Snapshot> {
    let mut at = 0;
    sizes
        .iter()
        .zip(starts)
        .map(|(&n, cells)| {
            let mut part = s.clone();
            for f in &mut part.fields {
                f.data = f.data[at * f.components..(at + n) * f.components].to_vec();
            }
            part.kind = s.kind[at..at + n].to_vec();
            part.id = s.id[at..at + n].to_vec();
            part.cell_starts = cells.clone();
            part.counters = vec![("injected".into(), n as u64), ("next_id".into(), u64::MAX - 1)];
            at += n;
            part
        })
        .collect()
}

#[test]
fn a_snapshot_written_in_parts_reads_back_whole_and_refuses_a_missing_or_foreign_part() {
    use plumesph::output::snapshot::{part_name, write_manifest, write_part};
    let dir = test_dir("parts");
    let mut whole = snapshot(3, 10, 300, 0.75);
    // Three ranks' cells end to end: 4 particles in 2 cells, none in 1 cell, 6 in 3 cells.
    whole.cell_starts = vec![0, 1, 4, 4, 6, 6, 10];
    let sizes = [4, 0, 6];
    let starts = [vec![0, 1, 4], vec![0, 0], vec![0, 2, 2, 6]];
    let parts = split(&whole, &sizes, &starts);
    let name = "snap_00000300.h5";
    for (rank, part) in parts.iter().enumerate() {
        write_part(&dir.join(part_name(name, rank)), part, rank, parts.len()).unwrap();
    }
    let counters = vec![("injected".to_string(), 10), ("next_id".to_string(), u64::MAX - 1)];
    let manifest = dir.join(name);
    write_manifest(&manifest, &parts[0], &[4, 0, 6], &counters).unwrap();
    no_temp_files(&dir);

    let back = read_snapshot(&manifest).unwrap();
    assert_same(&whole, &back);
    assert_eq!(back.cell_starts, whole.cell_starts, "the parts' cell starts end to end");
    assert_eq!(back.counters, counters);
    assert_eq!(read_snapshot_header(&manifest).unwrap().3, 10);

    // The series lists the manifest alone, with its parts; the XDMF step is their spatial collection.
    let series = scan_series(&dir, None).unwrap();
    assert_eq!(series.len(), 1, "{series:?}");
    assert_eq!((series[0].count, series[0].parts.clone()), (10, vec![4, 0, 6]));
    let xdmf = dir.join("series.xdmf");
    write_xdmf(&xdmf, &series).unwrap();
    let text = std::fs::read_to_string(&xdmf).unwrap();
    assert_balanced_xml(&text);
    for want in [
        "CollectionType=\"Spatial\"",
        "NumberOfElements=\"4\"",
        "Dimensions=\"4 3\" NumberType=\"Float\" Precision=\"8\">snap_00000300.rank0000.h5:/position<",
        "Dimensions=\"6\" NumberType=\"Float\" Precision=\"8\">snap_00000300.rank0002.h5:/density<",
    ] {
        assert!(text.contains(want), "series.xdmf lacks {want:?}:\n{text}");
    }
    assert!(!text.contains("rank0001"), "a part without particles is no grid:\n{text}");

    // Another tool reads the manifest as one snapshot through its virtual datasets, from any directory.
    if let Ok(out) =
        std::process::Command::new("h5dump").args(["-d", "/id", "-w", "0"]).arg(&manifest).current_dir("/").output()
    {
        let dump = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "h5dump of the manifest failed: {}", String::from_utf8_lossy(&out.stderr));
        let last = whole.id.last().unwrap().to_string();
        assert!(dump.contains(&whole.id[0].to_string()) && dump.contains(&last), "h5dump -d /id:\n{dump}");
    } else {
        println!("h5dump not available: the virtual datasets' check did not run");
    }

    // A part given for the snapshot is refused with the snapshot to give.
    let e = error_text(read_snapshot(&dir.join(part_name(name, 2))));
    assert!(e.contains("one rank's part") && e.contains(name), "{e}");
    // A part of another step in a part's place.
    let mut other = parts[2].clone();
    other.step = 299;
    write_part(&dir.join(part_name(name, 2)), &other, 2, 3).unwrap();
    let e = error_text(read_snapshot(&manifest));
    assert!(e.contains("rank0002") && e.contains("step 299"), "{e}");
    // A missing part.
    std::fs::remove_file(dir.join(part_name(name, 2))).unwrap();
    let e = error_text(read_snapshot(&manifest));
    assert!(e.contains("snap_00000300.rank0002.h5") && e.contains("rank 2 of 3"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
