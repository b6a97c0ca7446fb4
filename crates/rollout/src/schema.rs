//! Protobuf schemas embedded in shards, as binary `FileDescriptorSet`s built here: Foxglove's
//! `foxglove.RawImage` (image streams) and the helpers the worlds' episode messages
//! (`babyai::episode`, `tabletop::episode`) describe themselves with, so that any protobuf reader (the official `mcap` Python reader with `mcap-protobuf-support`,
//! Foxglove) decodes the messages without our code.

use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::Timestamp;
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

/// Schema name of the frame messages.
pub const RAW_IMAGE_SCHEMA: &str = "foxglove.RawImage";

/// Foxglove's raw image message (field numbers as in foxglove-sdk's `RawImage.proto`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct RawImage {
    /// Time of the frame.
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    /// Coordinate frame of the camera.
    #[prost(string, tag = "7")]
    pub frame_id: String,
    /// Width in pixels.
    #[prost(fixed32, tag = "2")]
    pub width: u32,
    /// Height in pixels.
    #[prost(fixed32, tag = "3")]
    pub height: u32,
    /// Pixel encoding (`rgb8` here).
    #[prost(string, tag = "4")]
    pub encoding: String,
    /// Bytes per row.
    #[prost(fixed32, tag = "5")]
    pub step: u32,
    /// Pixels, row-major.
    #[prost(bytes = "vec", tag = "6")]
    pub data: Vec<u8>,
}

fn field(name: &str, number: i32, ty: Type, label: Label) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        label: Some(label as i32),
        r#type: Some(ty as i32),
        json_name: Some(json_name(name)),
        ..Default::default()
    }
}

fn json_name(name: &str) -> String {
    let mut out = String::new();
    let mut upper = false;
    for c in name.chars() {
        if c == '_' {
            upper = true;
        } else if upper {
            out.extend(c.to_uppercase());
            upper = false;
        } else {
            out.push(c);
        }
    }
    out
}

/// A singular proto3 field.
pub(crate) fn scalar(name: &str, number: i32, ty: Type) -> FieldDescriptorProto {
    field(name, number, ty, Label::Optional)
}

/// A repeated field (packed, for scalars, as proto3 does by default).
pub(crate) fn repeated(name: &str, number: i32, ty: Type) -> FieldDescriptorProto {
    field(name, number, ty, Label::Repeated)
}

/// A proto3 `optional` field: a synthetic one-field oneof.
pub(crate) fn optional(name: &str, number: i32, ty: Type, oneof_index: i32) -> FieldDescriptorProto {
    FieldDescriptorProto {
        oneof_index: Some(oneof_index),
        proto3_optional: Some(true),
        ..scalar(name, number, ty)
    }
}

/// A proto3 file of one message.
pub(crate) fn file(
    name: &str,
    package: &str,
    deps: &[&str],
    message: DescriptorProto,
) -> FileDescriptorProto {
    FileDescriptorProto {
        name: Some(name.into()),
        package: Some(package.into()),
        dependency: deps.iter().map(|d| d.to_string()).collect(),
        message_type: vec![message],
        syntax: Some("proto3".into()),
        ..Default::default()
    }
}

/// Fields 1-6, the same in every episode message: index, split, task, level, seed, retries.
pub(crate) fn identity_fields() -> Vec<FieldDescriptorProto> {
    use Type::*;
    vec![
        scalar("index", 1, Uint64),
        scalar("split", 2, String),
        scalar("task", 3, Uint32),
        scalar("level", 4, String),
        scalar("seed", 5, Uint64),
        scalar("retries", 6, Uint32),
    ]
}

/// The `FileDescriptorSet` of `foxglove.RawImage`, with `google.protobuf.Timestamp`.
pub fn raw_image_descriptor() -> Vec<u8> {
    use Type::*;
    let timestamp = DescriptorProto {
        name: Some("Timestamp".into()),
        field: vec![scalar("seconds", 1, Int64), scalar("nanos", 2, Int32)],
        ..Default::default()
    };
    let stamp_field = FieldDescriptorProto {
        type_name: Some(".google.protobuf.Timestamp".into()),
        ..scalar("timestamp", 1, Message)
    };
    let image = DescriptorProto {
        name: Some("RawImage".into()),
        field: vec![
            stamp_field,
            scalar("frame_id", 7, String),
            scalar("width", 2, Fixed32),
            scalar("height", 3, Fixed32),
            scalar("encoding", 4, String),
            scalar("step", 5, Fixed32),
            scalar("data", 6, Bytes),
        ],
        ..Default::default()
    };
    let stamp_file = file("google/protobuf/timestamp.proto", "google.protobuf", &[], timestamp);
    let image_file = file("foxglove/RawImage.proto", "foxglove", &["google/protobuf/timestamp.proto"], image);
    FileDescriptorSet { file: vec![stamp_file, image_file] }.encode_to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_image_descriptor_decodes_and_names_its_message() {
        let set = FileDescriptorSet::decode(&raw_image_descriptor()[..]).unwrap();
        assert_eq!(set.file[1].dependency, ["google/protobuf/timestamp.proto"]);
        assert_eq!(set.file[1].message_type[0].name(), "RawImage");
    }
}
