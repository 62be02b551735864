//! Write-time measurement of a large `.vtu` frame, for `docs/io.md`.
//!
//! ```text
//! cargo bench -p rsph-io --bench vtu_write_timing [-- N [DIR]]
//! ```
//!
//! Writes N particles (default 1 000 000) with a 3-component vector and three scalars, with
//! [`rsph_io::write_vtu`] in each encoding and, for comparison, with vtkio's own XML writer,
//! and reports the median of three runs and the file size. Also times a checkpoint of the same
//! particles (2-D positions, volume, four unknowns). Files go to DIR (default: the system
//! temporary directory) and are removed afterwards.

use std::path::Path;
use std::time::Instant;

use rsph_io::{Checkpoint, Encoding, PointArray, PointData, read_vtu, write_vtu};

fn median_seconds(mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..3)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[1]
}

/// The same frame written through vtkio's model and XML serializer.
fn write_with_vtkio(
    path: &Path,
    points: &[[f64; 3]],
    vector: &[[f64; 3]],
    scalars: [(&str, &[f64]); 3],
    zlib: bool,
) {
    use vtkio::IOBuffer;
    use vtkio::model::{
        Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType,
        UnstructuredGridPiece, Version, VertexNumbers, Vtk,
    };
    use vtkio::xml::Compressor;
    let n = points.len();
    let mut point_data = vec![Attribute::DataArray(DataArray {
        name: "velocity".into(),
        elem: ElementType::Vectors,
        data: IOBuffer::F64(vector.as_flattened().to_vec()),
    })];
    for (name, values) in scalars {
        point_data.push(Attribute::DataArray(DataArray {
            name: name.into(),
            elem: ElementType::Scalars {
                num_comp: 1,
                lookup_table: None,
            },
            data: IOBuffer::F64(values.to_vec()),
        }));
    }
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: IOBuffer::F64(points.as_flattened().to_vec()),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: (0..n as u64).collect(),
                    offsets: (1..=n as u64).collect(),
                },
                types: vec![CellType::Vertex; n],
            },
            data: Attributes {
                point: point_data,
                cell: Vec::new(),
            },
        }),
    };
    let (compressor, level) = if zlib {
        (Compressor::ZLib, 6)
    } else {
        (Compressor::None, 0)
    };
    vtk.try_into_xml_format(compressor, level)
        .expect("vtkio converts the model")
        .export(path)
        .expect("vtkio writes the file");
}

fn main() {
    // `cargo bench` appends `--bench`.
    let mut args = std::env::args().skip(1).filter(|a| a != "--bench");
    let n: usize = args
        .next()
        .map(|a| a.parse().expect("N must be an integer"))
        .unwrap_or(1_000_000);
    let dir = args
        .next()
        .map(std::path::PathBuf::from)
        .unwrap_or_else(std::env::temp_dir)
        .join(format!("rsph-io-timing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create the output directory");

    // A jittered square lattice and smooth fields, like a 2-D run.
    let side = (n as f64).sqrt().ceil() as usize;
    let h = 1.0 / side as f64;
    let points: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let (a, b) = ((i % side) as f64, (i / side) as f64);
            let jitter = 0.1 * h * ((i as f64) * 0.618_033_988_749_895).fract();
            [(a + 0.5) * h + jitter, (b + 0.5) * h - jitter, 0.0]
        })
        .collect();
    let phase = |p: &[f64; 3]| 2.0 * std::f64::consts::PI * (p[0] + 2.0 * p[1]);
    let vector: Vec<[f64; 3]> = points
        .iter()
        .map(|p| [phase(p).cos(), 2.0 * phase(p).cos(), 0.0])
        .collect();
    let pressure: Vec<f64> = points.iter().map(|p| phase(p).sin()).collect();
    let volume = vec![h * h; n];
    let error: Vec<f64> = pressure.iter().map(|q| 1e-6 * q * q).collect();
    let scalars = [
        ("pressure", &pressure[..]),
        ("volume", &volume[..]),
        ("error", &error[..]),
    ];
    let frame = scalars.iter().fold(
        PointData::new(&points).with(PointArray::vector("velocity", &vector)),
        |f, (name, values)| f.with(PointArray::scalar(name, values)),
    );

    println!(
        "{n} particles, points + 1 vector + 3 scalars, {} rayon threads, median of 3 runs",
        rayon::current_num_threads()
    );
    println!("{:<28} {:>10} {:>10}", "writer", "seconds", "MB");
    let report = |label: &str, path: &Path, seconds: f64| {
        let mb = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0) as f64 / 1e6;
        println!("{label:<28} {seconds:>10.3} {mb:>10.1}");
    };
    for encoding in [Encoding::Binary, Encoding::Zlib, Encoding::Ascii] {
        let path = dir.join(format!("rsph-{encoding:?}.vtu"));
        let t = median_seconds(|| write_vtu(&path, &frame, encoding).expect("write"));
        report(&format!("rsph-io write_vtu {encoding:?}"), &path, t);
    }
    for zlib in [false, true] {
        let path = dir.join(format!("vtkio-{zlib}.vtu"));
        let t = median_seconds(|| write_with_vtkio(&path, &points, &vector, scalars, zlib));
        let label = if zlib {
            "vtkio 0.7 writer, zlib"
        } else {
            "vtkio 0.7 writer, binary"
        };
        report(label, &path, t);
    }
    let path = dir.join("rsph-Binary.vtu");
    let t = median_seconds(|| {
        read_vtu(&path).expect("read");
    });
    report("read_vtu (vtkio) Binary", &path, t);

    let checkpoint = Checkpoint {
        dim: 2,
        components: 4,
        step: 1000,
        time: 0.5,
        positions: points.iter().flat_map(|p| [p[0], p[1]]).collect(),
        volumes: volume.clone(),
        states: (0..4 * n).map(|k| pressure[k / 4] * k as f64).collect(),
        reference_positions: points.iter().flat_map(|p| [p[0], p[1]]).collect(),
        spacetime_error_squared: 0.0,
        boundary_flux: Vec::new(),
        configuration: "[model]\nname = \"acoustics\"\n".into(),
    };
    let path = dir.join("checkpoint.rsph");
    let t = median_seconds(|| checkpoint.write(&path).expect("write checkpoint"));
    report("Checkpoint::write (d=2, p=4)", &path, t);
    let t = median_seconds(|| {
        Checkpoint::read(&path).expect("read checkpoint");
    });
    report("Checkpoint::read", &path, t);

    std::fs::remove_dir_all(&dir).expect("clean up");
}
