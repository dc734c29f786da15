//! A 3-D scene of shaded primitives and the fixed camera that draws it: the URDF collision
//! shapes (boxes, cylinders, spheres, capsules) of the robot and the chair, placed by the
//! models' forward kinematics, cut into flat polygons and painted far to near (the painter's
//! algorithm) with one directional light, over a floor with a grid and the shapes' shadows.
//!
//! Every shape is convex, so back faces are culled and the faces of one shape never overlap
//! each other; between shapes, depth is decided per face by its mean depth, which is right for
//! the separate links of a robot and a chair (a picture, not a collision check).

use model::{Geometry, RobotModel};
use nalgebra::{Isometry3, Point3, Unit, Vector3};

use super::canvas::{Canvas, Rgb};

/// Segments around a cylinder, capsule or sphere.
const ROUND_SEGMENTS: usize = 16;
/// Rings of a sphere from pole to pole (a hemisphere of a capsule has half of them).
const SPHERE_RINGS: usize = 8;

/// One flat polygon of a shape, in world coordinates.
#[derive(Clone, Debug)]
struct Face {
    points: Vec<Point3<f64>>,
    /// Outward unit normal.
    normal: Vector3<f64>,
    color: Rgb,
}

/// The shapes to draw, in world coordinates (the floor is the `z = 0` plane).
#[derive(Clone, Debug, Default)]
pub struct Scene {
    faces: Vec<Face>,
}

impl Scene {
    /// An empty scene.
    pub fn new() -> Scene {
        Scene::default()
    }

    /// Adds every collision shape of a kinematic model at joint values `q`, its root at
    /// `base` in the world, each link coloured by `color(link name, shape)`. Meshes (which
    /// the model keeps by name only) are not drawn.
    pub fn add_model(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        base: &Isometry3<f64>,
        color: impl Fn(&str, &Geometry) -> Rgb,
    ) {
        let poses = model.link_poses(q);
        for (link, pose) in model.links().iter().zip(&poses) {
            for element in &link.collisions {
                let c = color(&link.name, &element.geometry);
                self.add_geometry(&element.geometry, &(base * pose * element.origin), c);
            }
        }
    }

    /// Adds one primitive at a pose (its frame as URDF defines it: boxes centred, cylinders
    /// and capsules along z).
    pub fn add_geometry(&mut self, geometry: &Geometry, pose: &Isometry3<f64>, color: Rgb) {
        let mut local: Vec<Vec<Point3<f64>>> = Vec::new();
        match geometry {
            Geometry::Box { size } => box_faces(*size, &mut local),
            Geometry::Cylinder { radius, length } => {
                round_faces(*radius, 0.5 * length, 0, &mut local)
            }
            Geometry::Capsule { radius, length } => {
                round_faces(*radius, 0.5 * length, SPHERE_RINGS / 2, &mut local)
            }
            Geometry::Sphere { radius } => round_faces(*radius, 0.0, SPHERE_RINGS / 2, &mut local),
            Geometry::Mesh { .. } => return,
        }
        let centre = pose * Point3::origin();
        for poly in local {
            let points: Vec<Point3<f64>> = poly.iter().map(|p| pose * p).collect();
            if let Some(normal) = outward_normal(&points, &centre) {
                self.faces.push(Face {
                    points,
                    normal,
                    color,
                });
            }
        }
    }
}

/// Newell's normal of a planar polygon, turned to point away from `centre` (every shape is
/// convex and contains its frame origin); `None` for a degenerate polygon.
fn outward_normal(points: &[Point3<f64>], centre: &Point3<f64>) -> Option<Vector3<f64>> {
    let mut n = Vector3::zeros();
    for (i, a) in points.iter().enumerate() {
        let b = points[(i + 1) % points.len()];
        n.x += (a.y - b.y) * (a.z + b.z);
        n.y += (a.z - b.z) * (a.x + b.x);
        n.z += (a.x - b.x) * (a.y + b.y);
    }
    let n = n.try_normalize(1e-12)?;
    let mid = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / points.len() as f64;
    Some(if n.dot(&(mid - centre.coords)) < 0.0 {
        -n
    } else {
        n
    })
}

fn box_faces(size: Vector3<f64>, out: &mut Vec<Vec<Point3<f64>>>) {
    let h = size * 0.5;
    let corner = |sx: f64, sy: f64, sz: f64| Point3::new(sx * h.x, sy * h.y, sz * h.z);
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            // the four corners of the face at `sign` along `axis`, in order around it
            let quad = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .iter()
                .map(|&(u, v)| match axis {
                    0 => corner(sign, u, v),
                    1 => corner(u, sign, v),
                    _ => corner(u, v, sign),
                })
                .collect();
            out.push(quad);
        }
    }
}

/// A round shape along z: a side of half-length `half` (none when 0) closed by flat caps
/// (`rings == 0`, a cylinder) or by hemispheres of `rings` rings (a capsule; a sphere when
/// `half` is 0).
fn round_faces(radius: f64, half: f64, rings: usize, out: &mut Vec<Vec<Point3<f64>>>) {
    let n = ROUND_SEGMENTS;
    let ring = |z: f64, r: f64| -> Vec<Point3<f64>> {
        (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                Point3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    };
    let band = |lo: &[Point3<f64>], hi: &[Point3<f64>], out: &mut Vec<Vec<Point3<f64>>>| {
        for k in 0..n {
            let k1 = (k + 1) % n;
            let mut quad = vec![lo[k], lo[k1], hi[k1], hi[k]];
            quad.dedup();
            if quad.len() >= 3 {
                out.push(quad);
            }
        }
    };
    if half > 0.0 {
        band(&ring(-half, radius), &ring(half, radius), out);
    }
    if rings == 0 {
        out.push(ring(-half, radius));
        out.push(ring(half, radius));
        return;
    }
    for side in [-1.0, 1.0] {
        // latitude bands from the equator (at +-half) to the pole
        let mut prev = ring(side * half, radius);
        for i in 1..=rings {
            let phi = std::f64::consts::FRAC_PI_2 * i as f64 / rings as f64;
            let next = if i == rings {
                vec![Point3::new(0.0, 0.0, side * (half + radius)); n]
            } else {
                ring(side * (half + radius * phi.sin()), radius * phi.cos())
            };
            band(&prev, &next, out);
            prev = next;
        }
    }
}

/// A perspective camera looking at a fixed part of the world, fitted to a viewport.
#[derive(Clone, Debug)]
pub struct Camera {
    eye: Point3<f64>,
    right: Vector3<f64>,
    up: Vector3<f64>,
    forward: Vector3<f64>,
    focal: f64,
    centre: (f64, f64),
}

/// Where the camera stands and what it must show.
#[derive(Clone, Debug)]
pub struct View {
    /// The point looked at (world).
    pub target: Point3<f64>,
    /// Direction from the target to the eye: azimuth from +x towards +y (rad).
    pub azimuth: f64,
    /// Elevation above the floor plane (rad).
    pub elevation: f64,
    /// Distance from the target to the eye (m).
    pub distance: f64,
    /// Corners of a world box that must fit in the picture.
    pub fit: (Point3<f64>, Point3<f64>),
    /// The floor drawn: `x` and `y` ranges (m) and the grid spacing (m).
    pub floor: ([f64; 2], [f64; 2], f64),
    /// Direction towards the light (world; normalised when used).
    pub light: Vector3<f64>,
}

impl View {
    /// The fixed three-quarter view of the chair scene: from in front of the robot and to its
    /// left, above, so that the robot, both arms and the chair's seat angle are all seen.
    pub fn three_quarter() -> View {
        View {
            target: Point3::new(0.3, 0.0, 0.6),
            azimuth: 68f64.to_radians(),
            elevation: 24f64.to_radians(),
            distance: 3.4,
            fit: (
                Point3::new(-0.35, -0.45, 0.0),
                Point3::new(0.95, 0.45, 1.35),
            ),
            floor: ([-0.8, 1.5], [-1.0, 1.0], 0.25),
            light: Vector3::new(0.35, 0.55, 1.0),
        }
    }

    /// The same direction of view, closer, fitted to the chair and the space the arms reach
    /// it through: for grasp candidates, which are a few centimetres long.
    pub fn three_quarter_chair() -> View {
        View {
            target: Point3::new(0.55, 0.0, 0.5),
            distance: 2.6,
            fit: (Point3::new(0.25, -0.32, 0.0), Point3::new(0.9, 0.32, 1.05)),
            ..View::three_quarter()
        }
    }

    /// The camera of this view for a viewport of `width` by `height` pixels: the focal length
    /// is the largest at which every corner of the fit box lies inside with a 4 % margin.
    pub fn camera(&self, width: u32, height: u32) -> Camera {
        let dir = Vector3::new(
            self.elevation.cos() * self.azimuth.cos(),
            self.elevation.cos() * self.azimuth.sin(),
            self.elevation.sin(),
        );
        let eye = self.target + dir * self.distance;
        let forward = -dir;
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        let (w, h) = (width as f64, height as f64);
        let (lo, hi) = self.fit;
        let mut focal = f64::INFINITY;
        for i in 0..8 {
            let p = Point3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            let d = p - eye;
            let z = d.dot(&forward).max(1e-3);
            let (x, y) = (d.dot(&right).abs() / z, d.dot(&up).abs() / z);
            focal = focal
                .min(0.46 * w / x.max(1e-9))
                .min(0.46 * h / y.max(1e-9));
        }
        Camera {
            eye,
            right,
            up,
            forward,
            focal,
            centre: (0.5 * w, 0.5 * h),
        }
    }
}

impl Camera {
    /// Pixel position and depth of a world point; `None` behind the camera.
    fn project(&self, p: &Point3<f64>) -> Option<(f32, f32, f64)> {
        let d = p - self.eye;
        let z = d.dot(&self.forward);
        if z < 0.05 {
            return None;
        }
        let x = self.centre.0 + self.focal * d.dot(&self.right) / z;
        let y = self.centre.1 - self.focal * d.dot(&self.up) / z;
        Some((x as f32, y as f32, z))
    }

    fn project_all(&self, points: &[Point3<f64>]) -> Option<(Vec<(f32, f32)>, f64)> {
        let mut out = Vec::with_capacity(points.len());
        let mut depth = 0.0;
        for p in points {
            let (x, y, z) = self.project(p)?;
            out.push((x, y));
            depth += z;
        }
        Some((out, depth / points.len() as f64))
    }
}

/// A polygon on screen (pixels).
type Screen = Vec<(f32, f32)>;

/// Colours of the floor.
const FLOOR: Rgb = Rgb(226, 226, 220);
const FLOOR_GRID: Rgb = Rgb(200, 200, 194);
const SHADOW: Rgb = Rgb(40, 40, 48);
/// Share of a face's colour lit without the light (ambient).
const AMBIENT: f64 = 0.38;

/// Draws the scene into `canvas` through `view`: the floor and its grid, the shadows of the
/// shapes on it, then the shapes, far to near.
pub fn draw(scene: &Scene, view: &View, canvas: &mut Canvas) {
    let cam = view.camera(canvas.width(), canvas.height());
    let light = Unit::new_normalize(view.light);
    let ([x0, x1], [y0, y1], step) = view.floor;
    let floor = [
        Point3::new(x0, y0, 0.0),
        Point3::new(x1, y0, 0.0),
        Point3::new(x1, y1, 0.0),
        Point3::new(x0, y1, 0.0),
    ];
    if let Some((poly, _)) = cam.project_all(&floor) {
        canvas.fill_polygon(&poly, FLOOR, 1.0, false);
    }
    let lines = |n: f64| {
        (0..)
            .map(move |i| i as f64 * step)
            .take_while(move |v| *v <= n + 1e-9)
    };
    for dx in lines(x1 - x0) {
        let seg = [Point3::new(x0 + dx, y0, 0.0), Point3::new(x0 + dx, y1, 0.0)];
        if let Some((pl, _)) = cam.project_all(&seg) {
            canvas.polyline(&pl, FLOOR_GRID, 1.0);
        }
    }
    for dy in lines(y1 - y0) {
        let seg = [Point3::new(x0, y0 + dy, 0.0), Point3::new(x1, y0 + dy, 0.0)];
        if let Some((pl, _)) = cam.project_all(&seg) {
            canvas.polyline(&pl, FLOOR_GRID, 1.0);
        }
    }

    // Shadows: each face lit by the light, projected along it onto the floor; all wound the
    // same way on screen so that their union is filled once.
    let mut shadows = Vec::new();
    for f in &scene.faces {
        if f.normal.dot(&light) <= 0.0 {
            continue;
        }
        let on_floor: Vec<Point3<f64>> = f
            .points
            .iter()
            .map(|p| p - light.into_inner() * (p.z.max(0.0) / light.z.max(1e-3)))
            .map(|p| Point3::new(p.x, p.y, 0.0))
            .collect();
        if let Some((mut poly, _)) = cam.project_all(&on_floor) {
            if signed_area(&poly) < 0.0 {
                poly.reverse();
            }
            shadows.push(poly);
        }
    }
    canvas.fill_union(&shadows, SHADOW, 0.22);

    // (mean depth, polygon on screen, shaded colour) of each face turned to the camera
    let mut visible: Vec<(f64, Screen, Rgb)> = Vec::new();
    for f in &scene.faces {
        let mid =
            f.points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / f.points.len() as f64;
        if f.normal.dot(&(cam.eye.coords - mid)) <= 0.0 {
            continue; // a back face of a convex shape
        }
        if let Some((poly, depth)) = cam.project_all(&f.points) {
            let lit = AMBIENT + (1.0 - AMBIENT) * f.normal.dot(&light).max(0.0);
            visible.push((depth, poly, f.color.scaled(lit)));
        }
    }
    visible.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, poly, color) in &visible {
        canvas.fill_polygon(poly, *color, 1.0, true);
    }
}

fn signed_area(poly: &[(f32, f32)]) -> f32 {
    let mut a = 0.0;
    for (i, p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        a += p.0 * q.1 - q.0 * p.1;
    }
    0.5 * a
}
