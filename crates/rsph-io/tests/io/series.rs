//! The CSV time-series writer, the particle CSV writer and the `.pvd` collection writer.

use std::path::{Path, PathBuf};

use quick_xml::events::Event;
use rsph_io::{
    CsvSeriesWriter, IoError, PointArray, PointData, PvdWriter, read_pvd, write_particles_csv,
};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("rsph-io-series")
        .join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const HEADER: [&str; 5] = ["step", "time", "dt", "mass_q", "l2_error"];

#[test]
fn series_rows_are_readable_while_the_writer_is_open() {
    let path = scratch("rows").join("diagnostics.csv");
    let mut w = CsvSeriesWriter::create(&path, &HEADER).unwrap();
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        "step,time,dt,mass_q,l2_error\n"
    );
    w.write_row(&[0.0, 0.0, 0.01, 1.0 / 3.0, f64::NAN]).unwrap();
    w.write_row(&[1.0, 0.01, 0.01, -0.0, 2.5e-17]).unwrap();
    // Not dropped yet: both rows must already be in the file.
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1], "0,0,0.01,0.3333333333333333,NaN");
    assert_eq!(lines[2], "1,0.01,0.01,-0,2.5e-17");
    // Every value parses back to the same bits.
    let back: Vec<f64> = lines[1].split(',').map(|f| f.parse().unwrap()).collect();
    assert_eq!(back[3].to_bits(), (1.0f64 / 3.0).to_bits());
    assert!(back[4].is_nan());

    let err = w.write_row(&[1.0, 2.0]).unwrap_err();
    assert!(matches!(err, IoError::InvalidInput { .. }), "{err}");
    assert!(err.to_string().contains("2 values for 5 columns"), "{err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 3);
    assert_eq!(w.columns(), HEADER);
}

#[test]
fn series_append_continues_an_existing_file() {
    let path = scratch("append").join("d.csv");
    let _ = std::fs::remove_file(&path);
    {
        // Creates the file when missing.
        let mut w = CsvSeriesWriter::append(&path, &HEADER).unwrap();
        w.write_row(&[0.0, 0.0, 0.1, 1.0, 0.0]).unwrap();
    }
    let mut w = CsvSeriesWriter::append(&path, &HEADER).unwrap();
    w.write_row(&[1.0, 0.1, 0.1, 1.0, 0.0]).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text,
        "step,time,dt,mass_q,l2_error\n0,0,0.1,1,0\n1,0.1,0.1,1,0\n"
    );

    let err = CsvSeriesWriter::append(&path, &["step", "time"]).unwrap_err();
    assert!(err.to_string().contains("differs"), "{err}");
}

#[test]
fn series_rejects_bad_headers() {
    let path = scratch("bad_header").join("d.csv");
    for header in [&[][..], &["a", ""], &["a,b"], &["a", "a"], &["x\"y"]] {
        let err = CsvSeriesWriter::create(&path, header).unwrap_err();
        assert!(
            matches!(err, IoError::InvalidInput { .. }),
            "{header:?}: {err}"
        );
    }
}

#[test]
fn particle_csv_has_coordinates_then_columns() {
    let path = scratch("particles").join("p.csv");
    let points = [[0.5, 1.5, 9.0], [2.0, -1.0, 9.0]];
    let q = [1.0, 2.0];
    let u = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
    let ids = [7u32, 8];
    let frame = PointData::new(&points)
        .with(PointArray::scalar("q", &q))
        .with(PointArray::vector("u", &u))
        .with(PointArray::ids("id", &ids));
    write_particles_csv(&path, 2, &frame).unwrap();
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        "x,y,q,u_0,u_1,u_2,id\n0.5,1.5,1,1,2,3,7\n2,-1,2,4,5,6,8\n"
    );
    assert!(matches!(
        write_particles_csv(&path, 4, &frame),
        Err(IoError::InvalidInput { .. })
    ));
    let clash = PointData::new(&points).with(PointArray::scalar("x", &q));
    assert!(matches!(
        write_particles_csv(&path, 1, &clash),
        Err(IoError::InvalidInput { .. })
    ));
}

/// Parses a `.pvd` with an XML parser and returns the (timestep, file) attributes of its
/// `DataSet` elements, failing on any XML error or on unbalanced elements.
fn parse_pvd(path: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut reader = quick_xml::Reader::from_str(&text);
    reader.config_mut().check_end_names = true;
    let mut stack: Vec<String> = Vec::new();
    let mut entries = Vec::new();
    let mut saw_collection = false;
    loop {
        match reader.read_event().expect("well-formed XML") {
            Event::Start(e) => {
                let name = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
                if name == "VTKFile" {
                    let t = e.try_get_attribute("type").unwrap().unwrap();
                    assert_eq!(t.unescape_value().unwrap(), "Collection");
                }
                saw_collection |= name == "Collection";
                stack.push(name);
            }
            Event::Empty(e) => {
                assert_eq!(e.name().as_ref(), b"DataSet");
                assert_eq!(stack, ["VTKFile", "Collection"]);
                let get = |k: &str| {
                    e.try_get_attribute(k)
                        .unwrap()
                        .unwrap()
                        .unescape_value()
                        .unwrap()
                        .into_owned()
                };
                entries.push((get("timestep"), get("file")));
            }
            Event::End(_) => {
                stack.pop().expect("balanced elements");
            }
            Event::Eof => break,
            _ => {}
        }
    }
    assert!(stack.is_empty() && saw_collection);
    entries
}

#[test]
fn pvd_is_well_formed_after_every_frame_and_lists_the_times() {
    let dir = scratch("pvd");
    let path = dir.join("run.pvd");
    let mut pvd = PvdWriter::create(&path).unwrap();
    assert!(parse_pvd(&path).is_empty());
    let times = [0.0, 0.1, 1.0 / 3.0, 2.5e-9, 12.0];
    for (k, &t) in times.iter().enumerate() {
        pvd.add(t, format!("frames/frame_{k:06}.vtu")).unwrap();
        // Rewritten after each frame: the file on disk is complete at every moment.
        let entries = parse_pvd(&path);
        assert_eq!(entries.len(), k + 1);
        for (j, (time, file)) in entries.iter().enumerate() {
            assert_eq!(time.parse::<f64>().unwrap().to_bits(), times[j].to_bits());
            assert_eq!(*file, format!("frames/frame_{j:06}.vtu"));
        }
    }
    assert!(!dir.join("run.pvd.tmp").exists());
    pvd.add(13.0, "odd & <name>.vtu").unwrap();
    assert_eq!(parse_pvd(&path).last().unwrap().1, "odd & <name>.vtu");
    assert_eq!(pvd.entries().len(), 6);

    assert!(matches!(
        pvd.add(f64::NAN, "x.vtu"),
        Err(IoError::InvalidInput { .. })
    ));
    assert!(matches!(
        pvd.add(1.0, ""),
        Err(IoError::InvalidInput { .. })
    ));
    assert_eq!(parse_pvd(&path).len(), 6);

    let restarted = PvdWriter::with_entries(&path, pvd.entries()[..2].to_vec()).unwrap();
    assert_eq!(parse_pvd(&path).len(), 2);
    assert_eq!(restarted.entries(), &pvd.entries()[..2]);
}

#[test]
fn a_resumed_series_drops_the_rows_after_the_resumed_step() {
    let path = scratch("resume").join("diagnostics.csv");
    let mut w = CsvSeriesWriter::create(&path, &HEADER).unwrap();
    // Steps 0..=8, then 5..=8 again (a series that was continued twice from step 4).
    for step in (0..=8).chain(5..=8) {
        let s = f64::from(step);
        w.write_row(&[s, 0.1 * s, 0.1, 1.0, f64::NAN]).unwrap();
    }
    drop(w);
    let mut w = CsvSeriesWriter::resume(&path, &HEADER, 4.0).unwrap();
    w.write_row(&[5.0, 0.5, 0.1, 1.0, f64::NAN]).unwrap();
    drop(w);
    let text = std::fs::read_to_string(&path).unwrap();
    let steps: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(steps, ["0", "1", "2", "3", "4", "5"], "{text}");
    // Nothing after the resumed step: nothing is dropped, the file is unchanged.
    let before = std::fs::read_to_string(&path).unwrap();
    drop(CsvSeriesWriter::resume(&path, &HEADER, 5.0).unwrap());
    assert_eq!(std::fs::read_to_string(&path).unwrap(), before);
    // Another header: refused, nothing is changed.
    let err = CsvSeriesWriter::resume(&path, &["step", "time"], 2.0).unwrap_err();
    assert!(err.to_string().contains("differs"), "{err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), before);
    // A missing file is created with the header.
    let fresh = scratch("resume").join("fresh.csv");
    let _ = std::fs::remove_file(&fresh);
    drop(CsvSeriesWriter::resume(&fresh, &HEADER, 3.0).unwrap());
    assert_eq!(
        std::fs::read_to_string(&fresh).unwrap(),
        "step,time,dt,mass_q,l2_error\n"
    );
    // A row whose first field is not a number is reported with its line.
    std::fs::write(
        &fresh,
        "step,time,dt,mass_q,l2_error\n0,0,0,1,NaN\nx,1,1,1,1\n",
    )
    .unwrap();
    let err = CsvSeriesWriter::resume(&fresh, &HEADER, 3.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 3") && err.contains("fresh.csv"), "{err}");
}

#[test]
fn a_collection_reads_back_as_written() {
    let dir = scratch("pvd-read");
    let path = dir.join("run.pvd");
    let mut pvd = PvdWriter::create(&path).unwrap();
    assert!(read_pvd(&path).unwrap().is_empty());
    for (k, t) in [0.0, 0.1, 1.0 / 3.0, 2.5e-17].into_iter().enumerate() {
        pvd.add(t, format!("a&b/frame_{k:05}.vtu")).unwrap();
    }
    let back = read_pvd(&path).unwrap();
    assert_eq!(back, pvd.entries());
    assert_eq!(back[2].time.to_bits(), (1.0f64 / 3.0).to_bits());
    assert_eq!(back[1].file, "a&b/frame_00001.vtu");
    // Damaged collections are errors naming the file.
    for (name, text) in [
        (
            "no-time.pvd",
            r#"<VTKFile><Collection><DataSet file="a.vtu"/></Collection></VTKFile>"#,
        ),
        (
            "bad-time.pvd",
            r#"<VTKFile><Collection><DataSet timestep="x" file="a.vtu"/></Collection></VTKFile>"#,
        ),
        (
            "no-file.pvd",
            r#"<VTKFile><Collection><DataSet timestep="1"/></Collection></VTKFile>"#,
        ),
        (
            "broken.pvd",
            r#"<VTKFile><Collection><DataSet timestep="1" file="a.vtu"/></Coll"#,
        ),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        match read_pvd(&p) {
            Err(e) => assert!(e.to_string().contains(name), "{name}: {e}"),
            Ok(v) => panic!("{name}: read as {v:?}"),
        }
    }
    let e = read_pvd(dir.join("missing.pvd")).unwrap_err();
    assert!(matches!(e, IoError::NotFound { .. }), "{e}");
}
