//! VTK output: one ImageData file (`.vti`) per snapshot, in SI coordinates, with point data
//! only (vtkio drops cell data on 2D grids when reading back); the membranes as PolyData
//! (`.vtp`, closed polylines); and a ParaView collection (`series.pvd`) listing every file with
//! its physical time.

use crate::cells::CellSystem;
use crate::observe::FlowField;
use std::io;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataSet, Extent, ImageDataPiece, Piece, PolyDataPiece,
    RangeExtent, Version, VertexNumbers, Vtk,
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

/// Build the PolyData model of the cells: one closed polyline per cell, positions wrapped into
/// the box, point data `force` (N/m) and `velocity` (m/s), cell data `cell_id`.
pub fn cells_to_vtk(cells: &CellSystem, title: &str) -> Vtk {
    let (x0, l) = (cells.x0_m, cells.box_length_m);
    let mut points = Vec::new();
    let mut force = Vec::new();
    let mut velocity = Vec::new();
    let mut connectivity = Vec::new();
    let mut offsets = Vec::new();
    let mut ids = Vec::new();
    let mut next = 0u64;
    for c in &cells.cells {
        // Shift the whole cell by whole box lengths so its centroid is inside the box; a cell
        // straddling the seam is drawn in one piece, partly outside.
        let shift = l * ((c.centroid()[0] - x0) / l).floor();
        let first = next;
        for ((p, f), v) in c.pos.iter().zip(&c.force).zip(&c.vel) {
            points.extend_from_slice(&[p[0] - shift, p[1], 0.0]);
            force.extend_from_slice(&[f[0], f[1], 0.0]);
            velocity.extend_from_slice(&[v[0], v[1], 0.0]);
            connectivity.push(next);
            next += 1;
        }
        connectivity.push(first);
        offsets.push(connectivity.len() as u64);
        ids.push(c.id as i32);
    }
    Vtk {
        version: Version::new_xml(1, 0),
        title: title.to_string(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::PolyData {
            meta: None,
            pieces: vec![Piece::Inline(Box::new(PolyDataPiece {
                points: points.into(),
                lines: Some(VertexNumbers::XML {
                    connectivity,
                    offsets,
                }),
                data: Attributes {
                    point: vec![
                        Attribute::vectors("force").with_data(force),
                        Attribute::vectors("velocity").with_data(velocity),
                    ],
                    cell: vec![Attribute::scalars("cell_id", 1).with_data(ids)],
                },
                ..Default::default()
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

/// The snapshot series of a run: `DIR/vtk/fluid_NNNNNN.vti` (part 0), `cells_NNNNNN.vtp`
/// (part 1, when there are cells) and `DIR/vtk/series.pvd` listing them all.
pub struct VtkSeries {
    dir: PathBuf,
    /// (time, part, file name)
    entries: Vec<(f64, u32, String)>,
    snapshots: usize,
}

impl VtkSeries {
    pub fn new(out_dir: &Path) -> io::Result<Self> {
        let dir = out_dir.join("vtk");
        std::fs::create_dir_all(&dir)?;
        Ok(VtkSeries {
            dir,
            entries: vec![],
            snapshots: 0,
        })
    }

    /// Continue a series from a checkpoint: the entries and snapshot count written so far.
    /// Rewrites `series.pvd` to list exactly those, and removes the snapshots numbered from
    /// `snapshots` on (what the run wrote after the checkpoint, at its end for one), so that
    /// the directory holds what a straight run to this point would, however the resumed run
    /// ends.
    pub fn resume(
        out_dir: &Path,
        entries: Vec<(f64, u32, String)>,
        snapshots: usize,
    ) -> io::Result<Self> {
        let mut s = Self::new(out_dir)?;
        s.entries = entries;
        s.snapshots = snapshots;
        if s.entries.is_empty() {
            // A straight run has written no collection before its first snapshot.
            let pvd = s.dir.join("series.pvd");
            if pvd.exists() {
                std::fs::remove_file(pvd)?;
            }
        } else {
            s.write_pvd()?;
        }
        for e in std::fs::read_dir(&s.dir)? {
            let name = e?.file_name();
            let Some(name) = name.to_str() else { continue };
            if super::vtk_snapshot_number(name).is_some_and(|k| k >= snapshots) {
                std::fs::remove_file(s.dir.join(name))?;
            }
        }
        Ok(s)
    }

    /// `(time, part, file name)` of every file listed so far.
    pub fn entries(&self) -> &[(f64, u32, String)] {
        &self.entries
    }

    /// Snapshots written so far.
    pub fn len(&self) -> usize {
        self.snapshots
    }

    pub fn is_empty(&self) -> bool {
        self.snapshots == 0
    }

    /// Write one snapshot (fluid, and cells if any) and update the collection file.
    pub fn write_snapshot(
        &mut self,
        field: &FlowField,
        cells: Option<&CellSystem>,
        title: &str,
    ) -> io::Result<()> {
        let k = self.snapshots;
        let name = format!("fluid_{k:06}.vti");
        let bytes = to_xml_bytes(flow_to_vtk(field, title))?;
        super::atomic_write(&self.dir.join(&name), &bytes)?;
        self.entries.push((field.time_s, 0, name));
        if let Some(c) = cells {
            let name = format!("cells_{k:06}.vtp");
            let bytes = to_xml_bytes(cells_to_vtk(c, title))?;
            super::atomic_write(&self.dir.join(&name), &bytes)?;
            self.entries.push((field.time_s, 1, name));
        }
        self.snapshots += 1;
        self.write_pvd()
    }

    fn write_pvd(&self) -> io::Result<()> {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, part, name) in &self.entries {
            s.push_str(&format!(
                "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"{part}\" file=\"{name}\"/>\n"
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        super::atomic_write(&self.dir.join("series.pvd"), s.as_bytes())
    }
}
