//! Topology and reference configuration: nodes, elements, bodies, materials.
//!
//! Element ids: triangles first (`0..n_triangles`), then quads
//! (`n_triangles..n_triangles + n_quads`), in input order.

use std::collections::HashMap;

use crate::config::Config;
use crate::element::quad4::Quad4;
use crate::element::tri3::{Tri3, inradius};
use crate::element::ElasticConstants;
use crate::error::InputError;
use crate::material::{Interaction, InteractionTable, Material};
use crate::math::Vec2;

/// How a body behaves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyDesc {
    /// Material index.
    pub material: usize,
    /// Rigid body: moves as a whole, element forces are not computed.
    pub rigid: bool,
    /// Takes part in contact.
    pub contact: bool,
}

/// Everything needed to build a [`Model`], as plain arrays.
#[derive(Clone, Debug, Default)]
pub struct ModelDesc {
    /// Reference node coordinates, m.
    pub nodes: Vec<Vec2>,
    /// Triangles (node indices, counter-clockwise).
    pub triangles: Vec<[usize; 3]>,
    /// Body of each triangle.
    pub triangle_body: Vec<usize>,
    /// Quads (node indices, counter-clockwise, convex).
    pub quads: Vec<[usize; 4]>,
    /// Body of each quad.
    pub quad_body: Vec<usize>,
    /// Bodies.
    pub bodies: Vec<BodyDesc>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Contact properties for every pair not listed in `pair_interactions`.
    pub default_interaction: Option<Interaction>,
    /// Per-pair contact properties `(material a, material b, properties)`;
    /// index `materials.len()` means rigid obstacles.
    pub pair_interactions: Vec<(usize, usize, Interaction)>,
    /// Radius of each body that is a disk grain, m (0: not a disk; empty: no disks). A
    /// disk is a rigid body of one triangle inscribed in it, whose nodes carry its
    /// motion; it touches others through its circle and has a disk's mass `pi r^2 rho t`
    /// and polar moment `m r^2 / 2`.
    pub disk_radius: Vec<f64>,
}

/// A body after validation.
#[derive(Clone, Debug)]
pub struct Body {
    /// Material index.
    pub material: u32,
    /// Rigid body flag.
    pub rigid: bool,
    /// Contact flag.
    pub contact: bool,
    /// Total (lumped) mass, kg.
    pub mass: f64,
    /// Polar moment of inertia about the reference centroid, kg m²: of its lumped node
    /// masses (½ m r² for a disk grain), the same whether the body is rigid or deformable.
    pub inertia: f64,
    /// Reference centroid, m.
    pub centroid0: Vec2,
    /// Radius of a disk grain, m (0 for a body of polygons; see [`ModelDesc::disk_radius`]).
    pub radius: f64,
}

/// A body's contact shape (see [`crate::contact::Polygon`]): a one-element body
/// touches others through its element's own polygon; a body of several elements
/// through the segments of its outer boundary, one per free edge, so that every
/// boundary node makes one contact and inner edges none.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Collider {
    /// The element it belongs to (for a segment, the element whose free edge it is).
    pub element: u32,
    /// Its body.
    pub body: u32,
    /// Polygon: the element's nodes (`u32::MAX` in the 4th slot of a triangle).
    /// Segment: start, end, start of the previous segment, end of the next.
    pub nodes: [u32; 4],
    /// Whether it is a boundary segment.
    pub segment: bool,
    /// Whether it is a disk grain's circle (centred on its triangle's nodes).
    pub disk: bool,
}

/// The validated, immutable model.
#[derive(Clone, Debug)]
pub struct Model {
    /// Out-of-plane thickness, m.
    pub thickness: f64,
    /// Materials.
    pub materials: Vec<Material>,
    /// Precomputed constants per material.
    pub constants: Vec<ElasticConstants>,
    /// Contact properties per material pair (last row: obstacles).
    pub interactions: InteractionTable,
    /// Reference node coordinates, m.
    pub x0: Vec<Vec2>,
    /// Lumped nodal masses, kg.
    pub mass: Vec<f64>,
    /// Body of each node.
    pub node_body: Vec<u32>,
    /// Triangles.
    pub tris: Vec<Tri3>,
    /// Quads.
    pub quads: Vec<Quad4>,
    /// Node indices of each element (`u32::MAX` in the 4th slot of triangles).
    pub elem_nodes: Vec<[u32; 4]>,
    /// Body of each element.
    pub elem_body: Vec<u32>,
    /// Reference inradius of each element, m.
    pub elem_inradius: Vec<f64>,
    /// Bodies (their nodes and elements: [`Model::body_nodes`], [`Model::body_elements`]).
    pub bodies: Vec<Body>,
    /// Body `b`'s nodes, ascending, are `body_node_list[body_node_offsets[b]..body_node_offsets[b + 1]]`.
    pub body_node_offsets: Vec<u32>,
    /// Every body's nodes, body after body.
    pub body_node_list: Vec<u32>,
    /// Body `b`'s elements, ascending, are `body_element_list[body_element_offsets[b]..body_element_offsets[b + 1]]`.
    pub body_element_offsets: Vec<u32>,
    /// Every body's elements, body after body.
    pub body_element_list: Vec<u32>,
    /// Contact shapes of the bodies with contact on: one-element bodies first-come by
    /// element, then boundary segments (see [`Collider`]), in element order.
    pub colliders: Vec<Collider>,
    /// For each node, the element-node force slots that act on it (CSR offsets).
    pub node_slot_offsets: Vec<u32>,
    /// Slot indices (see [`Model::slot`]).
    pub node_slots: Vec<u32>,
}

impl Model {
    /// Bytes held by the model's arrays (reference nodes, elements, bodies, colliders,
    /// the nodes' slot lists).
    pub fn memory(&self) -> usize {
        use crate::resources::bytes;
        bytes(&self.x0)
            + bytes(&self.mass)
            + bytes(&self.node_body)
            + bytes(&self.tris)
            + bytes(&self.quads)
            + bytes(&self.elem_nodes)
            + bytes(&self.elem_body)
            + bytes(&self.elem_inradius)
            + bytes(&self.bodies)
            + bytes(&self.body_node_offsets)
            + bytes(&self.body_node_list)
            + bytes(&self.body_element_offsets)
            + bytes(&self.body_element_list)
            + bytes(&self.colliders)
            + bytes(&self.node_slot_offsets)
            + bytes(&self.node_slots)
    }

    /// Nodes of body `b`, ascending.
    #[inline]
    pub fn body_nodes(&self, b: usize) -> &[u32] {
        group(&self.body_node_offsets, &self.body_node_list, b)
    }

    /// Elements of body `b`, ascending.
    #[inline]
    pub fn body_elements(&self, b: usize) -> &[u32] {
        group(&self.body_element_offsets, &self.body_element_list, b)
    }

    /// Number of elements.
    pub fn n_elements(&self) -> usize {
        self.tris.len() + self.quads.len()
    }

    /// Number of nodes of element `e` (3 or 4).
    #[inline]
    pub fn element_len(&self, e: usize) -> usize {
        if e < self.tris.len() { 3 } else { 4 }
    }

    /// Flat index of the force slot of local node `k` of element `e`.
    #[inline]
    pub fn slot(&self, e: usize, k: usize) -> usize {
        let nt = self.tris.len();
        if e < nt { 3 * e + k } else { 3 * nt + 4 * (e - nt) + k }
    }

    /// Number of element-node slots.
    pub fn n_slots(&self) -> usize {
        3 * self.tris.len() + 4 * self.quads.len()
    }

    /// Material of element `e`.
    #[inline]
    pub fn element_material(&self, e: usize) -> usize {
        self.bodies[self.elem_body[e] as usize].material as usize
    }

    /// Validates `d` and builds the model; one message per the first problem found,
    /// naming the offending index and the allowed range.
    pub fn new(d: &ModelDesc, config: &Config) -> Result<Model, InputError> {
        config.validate()?;
        crate::resources::check_model(crate::resources::ModelCounts {
            nodes: d.nodes.len(),
            triangles: d.triangles.len(),
            quads: d.quads.len(),
            bodies: d.bodies.len(),
        })?;
        let t = config.thickness;
        if d.materials.is_empty() {
            return Err(InputError::new("materials: at least one material is needed"));
        }
        for (i, m) in d.materials.iter().enumerate() {
            m.validate(i)?;
        }
        let nm = d.materials.len();
        let nb = d.bodies.len();
        let nn = d.nodes.len();
        for (i, b) in d.bodies.iter().enumerate() {
            if b.material >= nm {
                return Err(InputError::new(format!("body_material[{i}] = {}: material index must be in [0, {})", b.material, nm)));
            }
        }
        for (i, p) in d.nodes.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(InputError::new(format!("nodes[{i}] = ({}, {}): must be finite", p.x, p.y)));
            }
        }
        if d.triangle_body.len() != d.triangles.len() {
            return Err(InputError::new(format!(
                "triangle_body has {} entries, triangles has {}: must be equal",
                d.triangle_body.len(),
                d.triangles.len()
            )));
        }
        if d.quad_body.len() != d.quads.len() {
            return Err(InputError::new(format!("quad_body has {} entries, quads has {}: must be equal", d.quad_body.len(), d.quads.len())));
        }
        if d.triangles.is_empty() && d.quads.is_empty() {
            return Err(InputError::new("the model has no elements"));
        }
        let mut interactions = InteractionTable::uniform(nm, d.default_interaction.unwrap_or_default());
        if let Some(i) = d.default_interaction {
            i.validate("default_interaction")?;
        }
        for (k, &(a, b, it)) in d.pair_interactions.iter().enumerate() {
            if a > nm || b > nm {
                return Err(InputError::new(format!(
                    "interactions[{k}] = ({a}, {b}): material indices must be in [0, {nm}] ({nm} = obstacles)"
                )));
            }
            it.validate(&format!("interactions[{k}]"))?;
            interactions.set(a, b, it);
        }
        let constants: Vec<ElasticConstants> = d.materials.iter().map(ElasticConstants::from).collect();

        let check_element = |kind: &str, i: usize, nodes: &[usize], body: usize| -> Result<(), InputError> {
            for (k, &n) in nodes.iter().enumerate() {
                if n >= nn {
                    return Err(InputError::new(format!("{kind}[{i}][{k}] = {n}: node index must be in [0, {nn})")));
                }
            }
            for a in 0..nodes.len() {
                for b in a + 1..nodes.len() {
                    if nodes[a] == nodes[b] {
                        return Err(InputError::new(format!("{kind}[{i}] repeats node {}: nodes must be distinct", nodes[a])));
                    }
                }
            }
            if body >= nb {
                let field = if kind == "triangles" { "triangle_body" } else { "quad_body" };
                return Err(InputError::new(format!("{field}[{i}] = {body}: body index must be in [0, {nb})")));
            }
            Ok(())
        };

        let mut mass = vec![0.0; nn];
        let mut node_body = vec![u32::MAX; nn];
        let mut elem_nodes = Vec::with_capacity(d.triangles.len() + d.quads.len());
        let mut elem_body = Vec::with_capacity(elem_nodes.capacity());
        let mut elem_inradius = Vec::with_capacity(elem_nodes.capacity());
        let mut claim = |node: usize, body: usize, kind: &str, i: usize| -> Result<(), InputError> {
            if node_body[node] != u32::MAX && node_body[node] != body as u32 {
                return Err(InputError::new(format!(
                    "{kind}[{i}] uses node {node} of body {}: a node belongs to one body only (this element is in body {body})",
                    node_body[node]
                )));
            }
            node_body[node] = body as u32;
            Ok(())
        };
        let mut tris = Vec::with_capacity(d.triangles.len());
        for (i, (tri, &body)) in d.triangles.iter().zip(&d.triangle_body).enumerate() {
            check_element("triangles", i, tri, body)?;
            let x = tri.map(|n| d.nodes[n]);
            let mat = d.bodies[body].material;
            let el = Tri3::new(tri.map(|n| n as u32), x, t, mat as u32).map_err(|area| {
                InputError::new(if area < 0.0 {
                    format!("triangles[{i}] is clockwise (signed area {area:.3e} m²): nodes must be counter-clockwise")
                } else {
                    format!("triangles[{i}] is degenerate (area {area:.3e} m²): nodes must not be collinear")
                })
            })?;
            let m = d.materials[mat].density * el.volume0 / 3.0;
            for &n in tri {
                claim(n, body, "triangles", i)?;
                mass[n] += m;
            }
            elem_nodes.push([tri[0] as u32, tri[1] as u32, tri[2] as u32, u32::MAX]);
            elem_body.push(body as u32);
            elem_inradius.push(inradius(&x));
            tris.push(el);
        }
        let mut quads = Vec::with_capacity(d.quads.len());
        for (i, (q, &body)) in d.quads.iter().zip(&d.quad_body).enumerate() {
            check_element("quads", i, q, body)?;
            let x = q.map(|n| d.nodes[n]);
            let mat = d.bodies[body].material;
            let el = Quad4::new(q.map(|n| n as u32), x, t, mat as u32, &constants[mat], config.hourglass_coefficient, config.hourglass_damping).map_err(|c| {
                InputError::new(format!(
                    "quads[{i}] is clockwise, non-convex or degenerate (smallest corner cross product {c:.3e} m²): nodes must be counter-clockwise around a convex quad"
                ))
            })?;
            let m = Quad4::lumped_masses(&x, d.materials[mat].density, t);
            for (k, &n) in q.iter().enumerate() {
                claim(n, body, "quads", i)?;
                mass[n] += m[k];
            }
            elem_nodes.push(q.map(|n| n as u32));
            elem_body.push(body as u32);
            elem_inradius.push(inradius(&x));
            quads.push(el);
        }
        if let Some(n) = node_body.iter().position(|&b| b == u32::MAX) {
            return Err(InputError::new(format!("nodes[{n}] belongs to no element: every node must carry mass")));
        }
        // Disk grains: a disk's mass on its triangle's three nodes (equal shares, so the
        // centre of mass is their mean, which moves with the body).
        if !d.disk_radius.is_empty() && d.disk_radius.len() != nb {
            return Err(InputError::new(format!("disk_radius has {} entries, bodies has {nb}: must be equal (or empty)", d.disk_radius.len())));
        }
        if !d.disk_radius.is_empty() {
            // Each body's element count and first triangle (triangles come first in `elem_body`).
            let (mut elements_of, mut first_triangle) = (vec![0usize; nb], vec![usize::MAX; nb]);
            for (e, &b) in elem_body.iter().enumerate() {
                elements_of[b as usize] += 1;
                if e < tris.len() && first_triangle[b as usize] == usize::MAX {
                    first_triangle[b as usize] = e;
                }
            }
            for (b, &r) in d.disk_radius.iter().enumerate().filter(|(_, r)| **r != 0.0) {
                if !(r.is_finite() && r > 0.0) {
                    return Err(InputError::new(format!("disk_radius[{b}] = {r}: must be 0 (not a disk) or a finite radius > 0 m")));
                }
                if first_triangle[b] == usize::MAX || elements_of[b] != 1 || !d.bodies[b].rigid {
                    return Err(InputError::new(format!(
                        "disk_radius[{b}] = {r}: a disk grain must be a rigid body of exactly one triangle (body {b} has {} elements, rigid = {})",
                        elements_of[b], d.bodies[b].rigid
                    )));
                }
                let m = d.materials[d.bodies[b].material].density * t * std::f64::consts::PI * r * r / 3.0;
                for &n in &d.triangles[first_triangle[b]] {
                    mass[n] = m;
                }
            }
        }

        // Bodies: nodes, elements, mass, centroid, inertia.
        let mut bodies: Vec<Body> = d
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| Body {
                material: b.material as u32,
                rigid: b.rigid,
                contact: b.contact,
                mass: 0.0,
                inertia: 0.0,
                centroid0: Vec2::zeros(),
                radius: d.disk_radius.get(i).copied().unwrap_or(0.0),
            })
            .collect();
        for (n, &b) in node_body.iter().enumerate() {
            let body = &mut bodies[b as usize];
            body.mass += mass[n];
            body.centroid0 += mass[n] * d.nodes[n];
        }
        let (body_node_offsets, body_node_list) = group_by(&node_body, bodies.len());
        let (body_element_offsets, body_element_list) = group_by(&elem_body, bodies.len());
        let elements_of = |b: usize| group(&body_element_offsets, &body_element_list, b);
        for (i, b) in bodies.iter_mut().enumerate() {
            let elements = elements_of(i);
            if elements.is_empty() {
                return Err(InputError::new(format!("bodies[{i}] has no elements: every body needs at least one")));
            }
            b.centroid0 /= b.mass;
            if b.radius > 0.0 {
                b.inertia = 0.5 * b.mass * b.radius * b.radius; // a disk's, not its triangle's
                continue;
            }
            // The polar moment of its lumped node masses: what its nodes turn with while it
            // deforms, so a body turns alike rigid or deformable (for a one-triangle grain 4x
            // the triangle's exact moment, as in any lumped-mass explicit code).
            let c0 = b.centroid0;
            b.inertia = group(&body_node_offsets, &body_node_list, i).iter().map(|&n| mass[n as usize] * (d.nodes[n as usize] - c0).norm_squared()).sum();
        }

        // Colliders: one-element bodies through their element, others through their boundary.
        let mut edge_count: HashMap<(u32, u32), u32> = HashMap::new();
        for en in &elem_nodes {
            let len = if en[3] == u32::MAX { 3 } else { 4 };
            for k in 0..len {
                let (a, b) = (en[k], en[(k + 1) % len]);
                *edge_count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        let mut colliders = vec![];
        // Free edges of multi-element bodies, as they run in their (counter-clockwise)
        // element: the body lies on their left. Keyed by start and by end node.
        let mut from: HashMap<u32, (u32, u32)> = HashMap::new();
        let mut to: HashMap<u32, u32> = HashMap::new();
        let mut free_edges = vec![];
        for (e, en) in elem_nodes.iter().enumerate() {
            let b = elem_body[e] as usize;
            let body = &bodies[b];
            if !body.contact {
                continue;
            }
            if elements_of(b).len() == 1 {
                colliders.push(Collider { element: e as u32, body: elem_body[e], nodes: *en, segment: false, disk: body.radius > 0.0 });
                continue;
            }
            let len = if en[3] == u32::MAX { 3 } else { 4 };
            for k in 0..len {
                let (a, b) = (en[k], en[(k + 1) % len]);
                if edge_count[&(a.min(b), a.max(b))] == 1 {
                    let twice = if from.insert(a, (b, e as u32)).is_some() { Some(a) } else if to.insert(b, a).is_some() { Some(b) } else { None };
                    if let Some(node) = twice {
                        return Err(InputError::new(format!(
                            "bodies[{}]: its boundary passes through node {node} twice (elements touching at a corner only): a body's boundary must be simple loops",
                            elem_body[e]
                        )));
                    }
                    free_edges.push((a, b, e as u32));
                }
            }
        }
        for &(a, b, e) in &free_edges {
            let prev = to[&a];
            let next = from[&b].0;
            colliders.push(Collider { element: e, body: elem_body[e as usize], nodes: [a, b, prev, next], segment: true, disk: false });
        }

        // Node -> element-node slots (CSR), for the deterministic force gather.
        let mut model = Model {
            thickness: t,
            materials: d.materials.clone(),
            constants,
            interactions,
            x0: d.nodes.clone(),
            mass,
            node_body,
            tris,
            quads,
            elem_nodes,
            elem_body,
            elem_inradius,
            bodies,
            body_node_offsets,
            body_node_list,
            body_element_offsets,
            body_element_list,
            colliders,
            node_slot_offsets: vec![],
            node_slots: vec![],
        };
        // The node of each slot, in slot order (element by element, its nodes in turn).
        let slot_node: Vec<u32> =
            (0..model.n_elements()).flat_map(|e| model.elem_nodes[e][..model.element_len(e)].iter().copied()).collect();
        debug_assert_eq!(slot_node.len(), model.n_slots());
        (model.node_slot_offsets, model.node_slots) = group_by(&slot_node, nn);
        Ok(model)
    }
}

/// Group `g` of a CSR list made by [`group_by`].
#[inline]
fn group<'a>(offsets: &[u32], items: &'a [u32], g: usize) -> &'a [u32] {
    &items[offsets[g] as usize..offsets[g + 1] as usize]
}

/// The items `0..owner.len()` grouped by their owner (`owner[i] < n_groups`), ascending
/// within a group: CSR offsets (`n_groups + 1`) and the items, group after group.
fn group_by(owner: &[u32], n_groups: usize) -> (Vec<u32>, Vec<u32>) {
    let mut offsets = vec![0u32; n_groups + 1];
    for &g in owner {
        offsets[g as usize + 1] += 1;
    }
    for g in 0..n_groups {
        offsets[g + 1] += offsets[g];
    }
    let mut fill = offsets.clone();
    let mut items = vec![0u32; owner.len()];
    for (i, &g) in owner.iter().enumerate() {
        items[fill[g as usize] as usize] = i as u32;
        fill[g as usize] += 1;
    }
    (offsets, items)
}
