//! What the model generators (`arm_model`, `character_model`) share to write a glTF 2.0 binary:
//! a [`Writer`] that appends typed data to the one binary buffer with its buffer views and
//! accessors, and [`to_glb`], which packs the document and the buffer into a `.glb` file.
//! Everything is deterministic: the same calls give the same bytes.

use std::borrow::Cow;
use std::collections::BTreeMap;

/// The glTF JSON types a document is made of.
pub use gltf_json as json;
use jacobian_ik::skinning::VertexInfluences;
use json::validation::Checked::Valid;
use json::validation::USize64;

/// A document under construction and its binary chunk.
pub struct Writer {
    /// The document.
    pub root: json::Root,
    /// The binary chunk every view points into (buffer 0).
    pub bin: Vec<u8>,
}

/// What an accessor holds, for [`Writer::accessor`].
#[derive(Clone, Copy, Debug)]
pub enum Data<'a> {
    /// `f32` scalars (animation key times; written with their `min` and `max`).
    Scalars(&'a [f32]),
    /// 3-vectors (positions, with `min` and `max` when `bounded`; normals, translations).
    Vec3s(&'a [[f32; 3]], bool),
    /// 4-vectors (colours, weights, rotations).
    Vec4s(&'a [[f32; 4]]),
    /// 4 × `u16` joint indices.
    Joints(&'a [[u16; 4]]),
    /// Column-major 4×4 matrices (inverse binds).
    Mat4s(&'a [[f32; 16]]),
    /// `u32` triangle indices.
    Indices(&'a [u32]),
    /// Animation output: translations.
    Translations(&'a [[f32; 3]]),
    /// Animation output: rotations (unit quaternions, `x, y, z, w`).
    Rotations(&'a [[f32; 4]]),
}

impl Writer {
    /// An empty document that names its generator.
    #[must_use]
    pub fn new(generator: &str) -> Self {
        Self {
            root: json::Root {
                asset: json::Asset {
                    generator: Some(generator.into()),
                    ..Default::default()
                },
                ..Default::default()
            },
            bin: Vec::new(),
        }
    }

    /// Appends `data` to the binary chunk (4-byte aligned) with a buffer view and an accessor
    /// over it, and returns the accessor.
    pub fn accessor(&mut self, data: Data<'_>) -> json::Index<json::Accessor> {
        use json::accessor::{ComponentType as C, Type as T};
        use json::buffer::Target;
        let (bytes, count, component, type_, target, bounds) = match data {
            Data::Scalars(v) => {
                let (min, max) = bounds(v.iter().map(|&x| [x]));
                (
                    floats(v.iter().map(|&x| [x])),
                    v.len(),
                    C::F32,
                    T::Scalar,
                    None,
                    Some((min, max)),
                )
            }
            Data::Vec3s(v, bounded) => (
                floats(v.iter().copied()),
                v.len(),
                C::F32,
                T::Vec3,
                Some(Target::ArrayBuffer),
                bounded.then(|| bounds(v.iter().copied())),
            ),
            Data::Vec4s(v) => (
                floats(v.iter().copied()),
                v.len(),
                C::F32,
                T::Vec4,
                Some(Target::ArrayBuffer),
                None,
            ),
            Data::Joints(v) => (
                v.iter().flatten().flat_map(|i| i.to_le_bytes()).collect(),
                v.len(),
                C::U16,
                T::Vec4,
                Some(Target::ArrayBuffer),
                None,
            ),
            Data::Mat4s(v) => (
                floats(v.iter().copied()),
                v.len(),
                C::F32,
                T::Mat4,
                None,
                None,
            ),
            Data::Indices(v) => (
                v.iter().flat_map(|i| i.to_le_bytes()).collect(),
                v.len(),
                C::U32,
                T::Scalar,
                Some(Target::ElementArrayBuffer),
                None,
            ),
            // Animation data is not vertex data: no view target.
            Data::Translations(v) => (
                floats(v.iter().copied()),
                v.len(),
                C::F32,
                T::Vec3,
                None,
                None,
            ),
            Data::Rotations(v) => (
                floats(v.iter().copied()),
                v.len(),
                C::F32,
                T::Vec4,
                None,
                None,
            ),
        };
        let view = self.view(bytes, target);
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: Some(USize64(0)),
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min: bounds
                .as_ref()
                .map(|(min, _)| json::Value::from(min.clone())),
            max: bounds.map(|(_, max)| json::Value::from(max)),
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn view(
        &mut self,
        bytes: Vec<u8>,
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(&bytes);
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    /// The document with its one buffer declared, and the binary chunk.
    #[must_use]
    pub fn finish(mut self) -> (json::Root, Vec<u8>) {
        self.root.buffers.push(json::Buffer {
            byte_length: USize64::from(self.bin.len()),
            name: None,
            uri: None,
            extensions: None,
            extras: Default::default(),
        });
        (self.root, self.bin)
    }
}

/// A skinned mesh as both generators build it: rest-pose vertices with normals, colours and
/// bone influences, and triangle indices.
#[derive(Default, Debug, Clone)]
pub struct MeshBuffers {
    /// Rest positions (model space = world space at the bind pose).
    pub positions: Vec<[f32; 3]>,
    /// Unit normals.
    pub normals: Vec<[f32; 3]>,
    /// Linear RGBA vertex colours.
    pub colors: Vec<[f32; 4]>,
    /// Up to four bones per vertex (`JOINTS_0` / `WEIGHTS_0`).
    pub influences: Vec<VertexInfluences>,
    /// Counter-clockwise triangles.
    pub indices: Vec<u32>,
}

impl MeshBuffers {
    /// The buffers as [`Writer::skinned_vertices`] takes them.
    #[must_use]
    pub fn vertices(&self) -> SkinnedVertices<'_> {
        SkinnedVertices {
            positions: &self.positions,
            normals: &self.normals,
            colors: &self.colors,
            influences: &self.influences,
            indices: &self.indices,
        }
    }
}

/// A skinned mesh's vertices as [`Writer::skinned_vertices`] writes them: rest positions, unit
/// normals, linear RGBA colours, up to four bone influences per vertex, and triangles.
#[derive(Clone, Copy, Debug)]
pub struct SkinnedVertices<'a> {
    /// Rest positions (model space); written with their bounds.
    pub positions: &'a [[f32; 3]],
    /// Unit normals.
    pub normals: &'a [[f32; 3]],
    /// Vertex colours (`COLOR_0`).
    pub colors: &'a [[f32; 4]],
    /// Bone influences (`JOINTS_0` and `WEIGHTS_0`).
    pub influences: &'a [VertexInfluences],
    /// Counter-clockwise triangles.
    pub indices: &'a [u32],
}

/// The accessors [`Writer::skinned_vertices`] wrote.
#[derive(Clone, Copy, Debug)]
pub struct SkinnedAccessors {
    position: json::Index<json::Accessor>,
    normal: json::Index<json::Accessor>,
    color: json::Index<json::Accessor>,
    joints: json::Index<json::Accessor>,
    weights: json::Index<json::Accessor>,
    indices: json::Index<json::Accessor>,
}

impl Writer {
    /// Writes the inverse bind matrices of a skin's joints, `binds` being each joint's world
    /// transform at the bind pose.
    pub fn inverse_binds(
        &mut self,
        binds: &[jacobian_ik::glam::Mat4],
    ) -> json::Index<json::Accessor> {
        let inverse: Vec<[f32; 16]> = binds.iter().map(|m| m.inverse().to_cols_array()).collect();
        self.accessor(Data::Mat4s(&inverse))
    }

    /// Writes a skinned mesh's vertex data: positions, normals, colours, joints, weights and
    /// indices, in that order.
    pub fn skinned_vertices(&mut self, vertices: SkinnedVertices<'_>) -> SkinnedAccessors {
        let joints: Vec<[u16; 4]> = vertices.influences.iter().map(|i| i.joints).collect();
        let weights: Vec<[f32; 4]> = vertices.influences.iter().map(|i| i.weights).collect();
        SkinnedAccessors {
            position: self.accessor(Data::Vec3s(vertices.positions, true)),
            normal: self.accessor(Data::Vec3s(vertices.normals, false)),
            color: self.accessor(Data::Vec4s(vertices.colors)),
            joints: self.accessor(Data::Joints(&joints)),
            weights: self.accessor(Data::Vec4s(&weights)),
            indices: self.accessor(Data::Indices(vertices.indices)),
        }
    }
}

impl SkinnedAccessors {
    /// Adds a material named `name` (vertex colours, these factors) and a one-primitive
    /// triangle mesh of the same name over these accessors; returns the mesh.
    pub fn push_mesh(
        &self,
        root: &mut json::Root,
        name: &str,
        metallic: f32,
        roughness: f32,
    ) -> json::Index<json::Mesh> {
        let material = root.push(json::Material {
            name: Some(name.into()),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                metallic_factor: json::material::StrengthFactor(metallic),
                roughness_factor: json::material::StrengthFactor(roughness),
                ..Default::default()
            },
            ..Default::default()
        });
        let attributes = BTreeMap::from([
            (Valid(json::mesh::Semantic::Positions), self.position),
            (Valid(json::mesh::Semantic::Normals), self.normal),
            (Valid(json::mesh::Semantic::Colors(0)), self.color),
            (Valid(json::mesh::Semantic::Joints(0)), self.joints),
            (Valid(json::mesh::Semantic::Weights(0)), self.weights),
        ]);
        root.push(json::Mesh {
            name: Some(name.into()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: None,
                extras: Default::default(),
                indices: Some(self.indices),
                material: Some(material),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            }],
            weights: None,
            extensions: None,
            extras: Default::default(),
        })
    }
}

/// Packs a document and its binary chunk into a `.glb` file.
#[must_use]
pub fn to_glb(root: &json::Root, bin: Vec<u8>) -> Vec<u8> {
    let json = json::serialize::to_vec(root).expect("the glTF document serializes");
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            // `to_vec` computes the real length.
            length: 0,
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_vec().expect("the GLB container serializes")
}

fn floats<const N: usize>(values: impl Iterator<Item = [f32; N]>) -> Vec<u8> {
    values.flatten().flat_map(f32::to_le_bytes).collect()
}

fn bounds<const N: usize>(values: impl Iterator<Item = [f32; N]>) -> (Vec<f32>, Vec<f32>) {
    let (min, max) = values.fold(
        ([f32::INFINITY; N], [f32::NEG_INFINITY; N]),
        |(mut min, mut max), p| {
            for k in 0..N {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
            (min, max)
        },
    );
    (min.to_vec(), max.to_vec())
}
