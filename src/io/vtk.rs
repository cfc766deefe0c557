//! VTK XML files for ParaView and VTK: particles as PolyData (`.vtp`, one per frame, each
//! sphere a vertex carrying velocity, omega, radius and id), frames indexed by time in a
//! `.pvd` collection, and 2-d maps as ImageData (`.vti`). ASCII with every number in
//! Rust's shortest round-trip form, so nothing is lost and no C library is needed.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use glam::DVec3;

use crate::state::State;

const HEAD: &str = "<?xml version=\"1.0\"?>\n";

/// Space-separated values, shortest round-trip form.
fn join<T: std::fmt::Debug>(values: impl Iterator<Item = T>) -> String {
    let mut s = String::new();
    for (k, v) in values.enumerate() {
        if k > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{v:?}");
    }
    s
}

fn array(name: &str, kind: &str, components: usize, values: String) -> String {
    format!(
        "        <DataArray type=\"{kind}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">{values}</DataArray>\n"
    )
}

fn xyz(v: &[DVec3]) -> String {
    join(v.iter().flat_map(|p| p.to_array()))
}

/// One frame of particles: positions, and as point data `velocity`, `omega`, `radius` and
/// `id` (the external index); the time is a `TimeValue` field.
pub fn polydata(states: &[State], radius: f64, time: f64) -> String {
    let n = states.len();
    let pos: Vec<DVec3> = states.iter().map(|s| s.pos).collect();
    let vel: Vec<DVec3> = states.iter().map(|s| s.vel).collect();
    let spin: Vec<DVec3> = states.iter().map(|s| s.spin).collect();
    let mut out = String::with_capacity(n * 220 + 1024);
    out += HEAD;
    out += "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n";
    let _ = writeln!(
        out,
        "    <FieldData>\n      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{time:?}</DataArray>\n    </FieldData>"
    );
    let _ = writeln!(
        out,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    out += "      <Points>\n";
    out += &array("position", "Float64", 3, xyz(&pos));
    out += "      </Points>\n      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
    out += &array("velocity", "Float64", 3, xyz(&vel));
    out += &array("omega", "Float64", 3, xyz(&spin));
    out += &array("radius", "Float64", 1, join(std::iter::repeat_n(radius, n)));
    out += &array("id", "Int64", 1, join(0..n as i64));
    out += "      </PointData>\n      <Verts>\n";
    out += &array("connectivity", "Int64", 1, join(0..n as i64));
    out += &array("offsets", "Int64", 1, join(1..=n as i64));
    out += "      </Verts>\n    </Piece>\n  </PolyData>\n</VTKFile>\n";
    out
}

/// A `.pvd` collection: `(time, file relative to the .pvd)` per frame.
pub fn collection(frames: &[(f64, String)]) -> String {
    let mut out = String::from(HEAD);
    out += "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n";
    for (t, file) in frames {
        let _ = writeln!(
            out,
            "    <DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{file}\"/>"
        );
    }
    out += "  </Collection>\n</VTKFile>\n";
    out
}

/// A regular grid of cells: `dims` cells along x, y, z (one of them 1 for a map),
/// with cell arrays `(name, components, values)`, x fastest.
pub struct Image {
    pub origin: DVec3,
    pub spacing: f64,
    pub dims: [usize; 3],
    pub arrays: Vec<(String, usize, Vec<f64>)>,
}

pub fn image_data(im: &Image) -> String {
    let [nx, ny, nz] = im.dims;
    let extent = format!("0 {nx} 0 {ny} 0 {nz}");
    let mut out = String::from(HEAD);
    out += "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";
    let o = im.origin;
    let s = im.spacing;
    let _ = writeln!(
        out,
        "  <ImageData WholeExtent=\"{extent}\" Origin=\"{:?} {:?} {:?}\" Spacing=\"{s:?} {s:?} {s:?}\">\n    <Piece Extent=\"{extent}\">\n      <CellData>",
        o.x, o.y, o.z
    );
    for (name, components, values) in &im.arrays {
        debug_assert_eq!(values.len(), nx * ny * nz * components);
        out += &array(name, "Float64", *components, join(values.iter()));
    }
    out += "      </CellData>\n    </Piece>\n  </ImageData>\n</VTKFile>\n";
    out
}

/// Write a file atomically (ParaView may be reading the folder while the run goes on).
pub fn write(path: &Path, text: &str) -> Result<()> {
    crate::io::write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The numbers inside the `DataArray` named `name`.
    fn values(xml: &str, name: &str) -> Vec<f64> {
        let at = xml
            .find(&format!("Name=\"{name}\""))
            .expect("array present");
        let start = at + xml[at..].find('>').unwrap() + 1;
        let end = start + xml[start..].find('<').unwrap();
        xml[start..end]
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect()
    }

    #[test]
    fn frames_and_images_keep_every_bit_and_count() {
        let s = |x: f64| State {
            pos: DVec3::new(x, 0.1 + x, 1.0 / 3.0),
            vel: DVec3::new(-x, 1e-300, 0.7),
            spin: DVec3::new(0.0, x, -2.5),
        };
        let states = [s(0.1), s(0.2)];
        let xml = polydata(&states, 0.5, 1.25);
        assert!(xml.contains("NumberOfPoints=\"2\" NumberOfVerts=\"2\""));
        let vel: Vec<f64> = states.iter().flat_map(|s| s.vel.to_array()).collect();
        assert_eq!(values(&xml, "velocity"), vel);
        assert_eq!(values(&xml, "omega").len(), 6);
        assert_eq!(values(&xml, "radius"), vec![0.5, 0.5]);
        assert_eq!(values(&xml, "offsets"), vec![1.0, 2.0]);
        assert_eq!(values(&xml, "TimeValue"), vec![1.25]);

        let im = Image {
            origin: DVec3::ZERO,
            spacing: 0.5,
            dims: [3, 2, 1],
            arrays: vec![("v".into(), 3, (0..18).map(f64::from).collect())],
        };
        let xml = image_data(&im);
        assert!(xml.contains("WholeExtent=\"0 3 0 2 0 1\""));
        assert_eq!(values(&xml, "v").len(), 18);
        let pvd = collection(&[(0.0, "a.vtp".into()), (0.5, "b.vtp".into())]);
        assert_eq!(pvd.matches("<DataSet").count(), 2);
    }
}
