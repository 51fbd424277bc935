//! VTK output: one ImageData file (`.vti`) per snapshot, in SI coordinates, with point data
//! only (vtkio drops cell data on 2D grids when reading back), and a ParaView collection
//! (`series.pvd`) listing every file with its physical time.

use crate::observe::FlowField;
use std::io;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataSet, Extent, ImageDataPiece, Piece, RangeExtent, Version,
    Vtk,
};

/// Build the ImageData model of a flow field: `velocity` (m/s, 3 components), `pressure`
/// (Pa relative to the mean) and `wall` (0/1) as point data.
pub fn flow_to_vtk(field: &FlowField, title: &str) -> Vtk {
    let g = field.grid;
    let n = g.nodes();
    let mut velocity = Vec::with_capacity(3 * n);
    for k in 0..n {
        velocity.extend_from_slice(&[field.ux_m_s[k], field.uy_m_s[k], 0.0]);
    }
    let wall: Vec<u8> = field.solid.iter().map(|&s| s as u8).collect();
    let extent: RangeExtent = [0..=(g.nx as i32 - 1), 0..=(g.ny as i32 - 1), 0..=0];
    let attributes = Attributes {
        point: vec![
            Attribute::vectors("velocity").with_data(velocity),
            Attribute::scalars("pressure", 1).with_data(field.pressure_pa.clone()),
            Attribute::scalars("wall", 1).with_data(wall),
        ],
        cell: vec![],
    };
    Vtk {
        version: Version::new_xml(1, 0),
        title: title.to_string(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::ImageData {
            extent: Extent::Ranges(extent.clone()),
            // VTK points are the node centres.
            origin: [
                (g.origin_m.0 + 0.5 * g.dx_m) as f32,
                (g.origin_m.1 + 0.5 * g.dx_m) as f32,
                0.0,
            ],
            spacing: [g.dx_m as f32, g.dx_m as f32, g.dx_m as f32],
            meta: None,
            pieces: vec![Piece::Inline(Box::new(ImageDataPiece {
                extent: Extent::Ranges(extent),
                data: attributes,
            }))],
        },
    }
}

/// Serialise a VTK model to XML bytes.
pub fn to_xml_bytes(vtk: Vtk) -> io::Result<Vec<u8>> {
    let mut buf = Vec::new();
    vtk.write_xml(&mut buf)
        .map_err(|e| io::Error::other(format!("VTK serialisation failed: {e}")))?;
    Ok(buf)
}

/// The snapshot series of a run: `DIR/vtk/fluid_NNNNNN.vti` plus `DIR/vtk/series.pvd`.
pub struct VtkSeries {
    dir: PathBuf,
    entries: Vec<(f64, String)>,
}

impl VtkSeries {
    pub fn new(out_dir: &Path) -> io::Result<Self> {
        let dir = out_dir.join("vtk");
        std::fs::create_dir_all(&dir)?;
        Ok(VtkSeries {
            dir,
            entries: vec![],
        })
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Write one fluid snapshot and update the collection file.
    pub fn write_fluid(&mut self, field: &FlowField, title: &str) -> io::Result<PathBuf> {
        let name = format!("fluid_{:06}.vti", self.entries.len());
        let path = self.dir.join(&name);
        let bytes = to_xml_bytes(flow_to_vtk(field, title))?;
        super::atomic_write(&path, &bytes)?;
        self.entries.push((field.time_s, name));
        self.write_pvd()?;
        Ok(path)
    }

    fn write_pvd(&self) -> io::Result<()> {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, name) in &self.entries {
            s.push_str(&format!(
                "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{name}\"/>\n"
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        super::atomic_write(&self.dir.join("series.pvd"), s.as_bytes())
    }
}
