//! Buffer views and accessors checked against the bytes behind them before the crate's
//! reader trusts them: bounds, strides, element caps, sparse indices, attribute and index
//! types.

use ::gltf::accessor::{DataType, Dimensions};

use super::{Failure, Loader};

impl Loader<'_> {
    pub(super) fn check_views(&self) -> std::result::Result<(), Failure> {
        for view in self.document.views() {
            let buffer = &self.buffers[view.buffer().index()];
            // In u128: offsets are up to 2^64 in a hostile file, and must not wrap.
            let end = view.offset() as u128 + view.length() as u128;
            if end > buffer.len() as u128 {
                return Err(format!(
                    "bufferViews[{}] ends at byte {end}, past the end of buffers[{}] ({} bytes)",
                    view.index(),
                    view.buffer().index(),
                    buffer.len()
                ));
            }
        }
        Ok(())
    }

    /// Every accessor reads inside its buffer view, holds no more elements than the caps
    /// allow (checked before anything is allocated), and its sparse indices are increasing
    /// and in range: what the crate's reader assumes.
    pub(super) fn check_accessor(
        &self,
        accessor: &::gltf::Accessor<'_>,
    ) -> std::result::Result<(), Failure> {
        let what = format!("accessors[{}]", accessor.index());
        let count = accessor.count() as u64;
        let element = accessor.size() as u64;
        // A vertex takes 56 bytes once built; bound the elements by the file cap.
        let most = (self.options.limits.obj_bytes / 16).max(1);
        if count == 0 {
            return Err(format!("{what} has count 0"));
        }
        if count > most {
            return Err(format!(
                "{what} has {count} elements, over the limit of {most} (--max-obj-mib raises it)"
            ));
        }
        if let Some(view) = accessor.view() {
            let stride = view.stride().map_or(element, |s| s as u64);
            if stride < element {
                return Err(format!(
                    "{what}: bufferViews[{}] has byteStride {stride}, less than the element's {element} bytes",
                    view.index()
                ));
            }
            let end = accessor.offset() as u128
                + u128::from(stride) * u128::from(count - 1)
                + u128::from(element);
            if end > view.length() as u128 {
                return Err(format!(
                    "{what} reads {end} bytes of bufferViews[{}], which has {}",
                    view.index(),
                    view.length()
                ));
            }
        }
        if let Some(sparse) = accessor.sparse() {
            self.check_sparse(&sparse, count, element, &what)?;
        }
        Ok(())
    }

    /// A sparse accessor's indices and values lie inside their buffer views, and its indices
    /// are increasing and below the accessor's `count`.
    fn check_sparse(
        &self,
        sparse: &::gltf::accessor::sparse::Sparse<'_>,
        count: u64,
        element: u64,
        what: &str,
    ) -> std::result::Result<(), Failure> {
        let sparse_count = sparse.count() as u64;
        if sparse_count == 0 || sparse_count > count {
            return Err(format!(
                "{what}: sparse count {sparse_count} is not in 1..={count}"
            ));
        }
        let indices = sparse.indices();
        let index_size = match indices.index_type() {
            ::gltf::accessor::sparse::IndexType::U8 => 1u64,
            ::gltf::accessor::sparse::IndexType::U16 => 2,
            ::gltf::accessor::sparse::IndexType::U32 => 4,
        };
        let in_view = |view: ::gltf::buffer::View<'_>, offset: usize, bytes: u64, part: &str| {
            if view.stride().is_some() {
                return Err(format!(
                    "{what}: the sparse {part}' bufferViews[{}] has a byteStride, which glTF forbids there",
                    view.index()
                ));
            }
            let end = offset as u128 + u128::from(bytes);
            if end > view.length() as u128 {
                return Err(format!(
                    "{what}: the sparse {part} read {end} bytes of bufferViews[{}], which has {}",
                    view.index(),
                    view.length()
                ));
            }
            let start = view.offset() + offset;
            Ok(&self.buffers[view.buffer().index()][start..start + bytes as usize])
        };
        let index_bytes = in_view(
            indices.view(),
            indices.offset(),
            sparse_count * index_size,
            "indices",
        )?;
        let values = sparse.values();
        in_view(
            values.view(),
            values.offset(),
            sparse_count * element,
            "values",
        )?;
        let mut last: Option<u64> = None;
        for chunk in index_bytes.chunks_exact(index_size as usize) {
            let index = chunk
                .iter()
                .rev()
                .fold(0u64, |value, byte| value << 8 | u64::from(*byte));
            if index >= count || last.is_some_and(|last| index <= last) {
                return Err(format!(
                    "{what}: sparse index {index} is out of order or not below the count {count}"
                ));
            }
            last = Some(index);
        }
        Ok(())
    }
}

/// An attribute's accessor type must be one the spec allows for it (the reader would
/// otherwise reinterpret the bytes).
pub(super) fn check_attribute(
    semantic: &::gltf::Semantic,
    accessor: &::gltf::Accessor<'_>,
    what: &str,
) -> std::result::Result<(), Failure> {
    use ::gltf::Semantic;
    let (dimensions, data_type, normalized) = (
        accessor.dimensions(),
        accessor.data_type(),
        accessor.normalized(),
    );
    let ok = match semantic {
        Semantic::Positions | Semantic::Normals => {
            dimensions == Dimensions::Vec3 && data_type == DataType::F32
        }
        Semantic::Tangents => dimensions == Dimensions::Vec4 && data_type == DataType::F32,
        Semantic::TexCoords(_) => {
            dimensions == Dimensions::Vec2
                && (data_type == DataType::F32
                    || (normalized && matches!(data_type, DataType::U8 | DataType::U16)))
        }
        _ => true,
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{what}: {semantic:?} is accessors[{}] of {dimensions:?} {data_type:?}{}, which glTF does not allow for it",
            accessor.index(),
            if normalized { " normalized" } else { "" }
        ))
    }
}

/// A primitive's index accessor: in a buffer view without a stride (or sparse), and of
/// unsigned integer scalars.
pub(super) fn check_indices(
    indices: &::gltf::Accessor<'_>,
    what: &str,
) -> std::result::Result<(), Failure> {
    if indices.view().is_none() && indices.sparse().is_none() {
        return Err(format!(
            "{what}: indices accessors[{}] has no bufferView (all zeros)",
            indices.index()
        ));
    }
    if indices.view().is_some_and(|v| v.stride().is_some()) {
        return Err(format!(
            "{what}: indices accessors[{}] is in a bufferView with a byteStride, which glTF forbids",
            indices.index()
        ));
    }
    let ok = indices.dimensions() == Dimensions::Scalar
        && matches!(
            indices.data_type(),
            DataType::U8 | DataType::U16 | DataType::U32
        )
        && !indices.normalized();
    if !ok {
        return Err(format!(
            "{what}: indices accessors[{}] are not unsigned integer scalars",
            indices.index()
        ));
    }
    Ok(())
}
