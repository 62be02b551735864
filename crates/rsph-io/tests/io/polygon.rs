//! Polygon files for the shapes of a region: CSV and `.vtp`, and their errors.

use rsph_io::read_polygon;

fn file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("polygon");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn vertices_are_read_in_order_from_csv_and_vtp() {
    let csv = file("room.csv", "# a room\nx, y\n0,0\n2, 0\r\n\n2,1\n0,1\n");
    assert_eq!(
        read_polygon(&csv).unwrap(),
        [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]
    );
    // A polyline as ParaView writes one: the points in order (z = 0), the cells ignored.
    let vtp = file(
        "line.vtp",
        &super::VTP_THREE_POINTS.replace("0 0 0 0.5 0 0 1 0 0", "0 0 0 1 0 0 0 1 0"),
    );
    assert_eq!(
        read_polygon(&vtp).unwrap(),
        [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    );
}

#[test]
fn bad_polygon_files_name_the_file_and_the_line() {
    let cases = [
        ("header.csv", "x,volume\n0,1\n", "line 1", "'x,volume'"),
        (
            "field.csv",
            "x,y\n0,0\n1,zero\n0,1\n",
            "line 3",
            "y = 'zero'",
        ),
        ("count.csv", "x,y\n0,0\n1,0,3\n", "line 3", "3 fields"),
        ("short.csv", "x,y\n0,0\n1,0\n", "short.csv", "2 vertices"),
        (
            "inf.csv",
            "x,y\n0,0\ninf,0\n0,1\n",
            "line 3",
            "not a finite",
        ),
    ];
    for (name, text, place, what) in cases {
        let e = read_polygon(file(name, text)).unwrap_err().to_string();
        assert!(
            e.contains(name) && e.contains(place) && e.contains(what),
            "{name}: {e}"
        );
    }
    let off = file(
        "off.vtp",
        &super::VTP_THREE_POINTS.replace("0 0 0 0.5 0 0 1 0 0", "0 0 0 1 0 0.5 0 1 0"),
    );
    let e = read_polygon(&off).unwrap_err().to_string();
    assert!(e.contains("point 1") && e.contains("z = 0"), "{e}");
    let e = read_polygon(file("room.stl", "solid"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown extension"), "{e}");
}
