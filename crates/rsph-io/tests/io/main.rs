//! The file formats' integration tests, one binary: checkpoints (bitwise round trips, damaged
//! files), particle-set readers, CSV series, `.vtu`/`.pvd` output read back by vtkio, and
//! property-based fuzzing of the readers.

mod checkpoint;
mod fuzz;
mod mutate;
mod particles;
mod polygon;
mod series;
mod vtu;

/// Three points on the x axis with volumes 0.25, 0.5, 0.25, as ParaView writes a point cloud
/// (`.vtp`, vertex cells).
const VTP_THREE_POINTS: &str = r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
  <PolyData>
    <Piece NumberOfPoints="3" NumberOfVerts="3" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">
      <PointData>
        <DataArray type="Float64" Name="volume" format="ascii">0.25 0.5 0.25</DataArray>
      </PointData>
      <Points>
        <DataArray type="Float64" NumberOfComponents="3" format="ascii">0 0 0 0.5 0 0 1 0 0</DataArray>
      </Points>
      <Verts>
        <DataArray type="Int64" Name="connectivity" format="ascii">0 1 2</DataArray>
        <DataArray type="Int64" Name="offsets" format="ascii">1 2 3</DataArray>
      </Verts>
    </Piece>
  </PolyData>
</VTKFile>
"#;
