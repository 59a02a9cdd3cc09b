#pragma once
/// A thin wrapper over HDF5 for every difftop file (demonstrations, checkpoints, results).
///
/// Datasets are n-dimensional arrays in row-major (C) order with the shape stored in the file, exactly
/// as numpy and h5py see them: an image batch written with shape {T, H, W, 3} reads in Python as
/// f["data/demo_0/obs/rgb"][t, y, x, c] == data[((t * H + y) * W + x) * 3 + c].
///
///   difftop::h5::File f = difftop::h5::File::Create("demos.hdf5");
///   f.SetStringAttribute("env", "push_t");
///   difftop::h5::Group ep = f.CreateGroup("data/demo_0");        // intermediate groups are created
///   ep.Write<float>("actions", actions.data(), {steps, 4});
///   ep.Write<uint8_t>("obs/rgb", rgb.data(), {steps, 84, 84, 3}, WriteOptions::Gzip(4));
///   ...
///   difftop::h5::File in = difftop::h5::File::Open("demos.hdf5");
///   for (const std::string& name : in.OpenGroup("data").ListGroups()) { ... }
///   difftop::h5::Array<float> a = in.Read<float>("data/demo_0/actions", {-1, 4});  // shape-checked
///
/// Paths: a path starting with '/' is absolute in the file; any other path is relative to the group it
/// is used on. Components are separated by '/'.
///
/// Errors: every failure (missing file, not an HDF5 file, truncated or corrupt file, missing group or
/// dataset, wrong element type, wrong rank or shape, an existing name on write) throws difftop::DataError
/// with the message "<file>: <absolute object path>: <what is wrong and how to fix it>". HDF5's own
/// error printing is turned off: nothing is written to stderr.
///
/// Checksums: every dataset (numeric or text) carries the attribute "fnv1a64" (kChecksumAttribute): the
/// 64-bit FNV-1a digest (core/digest.h) of its elements' little-endian bytes in row-major order (of the
/// UTF-8 bytes for text), as 16 hex digits. Read and ReadString verify it and throw DataError
/// "<file>: <dataset>: checksum mismatch ..." when the data were damaged; ReadRows (a partial read)
/// does not. Datasets without the attribute (written by other tools) are read unchecked. numpy:
/// the digest of a.astype('<f4').tobytes() with FNV-1a 64.
///
/// Strings (text datasets, string attributes, the checksums) are written as fixed-length, NUL-padded UTF-8
/// (h5py: np.bytes_, dtype 'S'), which HDF5 stores in place. Reading accepts fixed-length strings (NUL-
/// terminated, NUL- or space-padded) from any file, and variable-length ones (difftop before fixed-length
/// strings; h5py's default for str) only from a file whose whole-file digest was checked (see File::Open):
/// HDF5 1.10 keeps them in the file's global heap, whose readers crash or hang on a damaged file
/// (fuzz/hdf5_findings/README.md). In any other file a variable-length string is a DataError naming the
/// attribute or dataset and the fix (re-save the file with difftop, or write fixed-length strings); its
/// type is checked first, which reads only the object header.
///
/// Types: element types are float32, float64, int32, int64 and uint8, stored in little-endian IEEE /
/// two's complement. Reading is strict: a float64 dataset read as float is a DataError (no silent
/// conversion); convert in the writer (numpy: a.astype(np.float32)).
///
/// Lifetime and threads: File and Group are cheap handles (copies share the open objects). The file stays
/// open until the File and every Group obtained from it are destroyed. HDF5 serializes all calls behind
/// one global lock (Debian's library is built thread-safe), so handles may be used from several threads,
/// but one handle must not be used concurrently with writes to the same object.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace difftop::h5 {

inline constexpr const char* kChecksumAttribute = "fnv1a64";
/// The longest value SetStringAttribute stores: a fixed-length string attribute lives in its group's object
/// header, whose messages HDF5 limits to 64 KiB. Longer text belongs in a text dataset (WriteString).
inline constexpr std::size_t kMaxStringAttributeBytes = 60000;

enum class DType { kFloat32, kFloat64, kInt32, kInt64, kUint8 };

/// "float32", "float64", "int32", "int64", "uint8" (numpy's names).
const char* DTypeName(DType dtype);

/// The DType of a C++ element type (float, double, int32_t, int64_t, uint8_t).
template <class T>
constexpr DType DTypeOf();
template <>
constexpr DType DTypeOf<float>() {
  return DType::kFloat32;
}
template <>
constexpr DType DTypeOf<double>() {
  return DType::kFloat64;
}
template <>
constexpr DType DTypeOf<int32_t>() {
  return DType::kInt32;
}
template <>
constexpr DType DTypeOf<int64_t>() {
  return DType::kInt64;
}
template <>
constexpr DType DTypeOf<uint8_t>() {
  return DType::kUint8;
}

/// Extents of a dataset, outermost first (numpy's shape). {} is a scalar (one element).
using Shape = std::vector<int64_t>;

/// "(3, 84, 84)"; "()" for a scalar.
std::string ShapeToString(const Shape& shape);
/// The number of elements (1 for a scalar).
int64_t NumElements(const Shape& shape);

/// How a dataset is stored. Defaults: contiguous, uncompressed.
struct WriteOptions {
  /// Chunk extents (same rank as the dataset, each in [1, extent]). Empty: contiguous storage, or, when
  /// gzip_level > 0, chunks of whole slices of the first dimension of about 256 KiB. A dataset with a
  /// zero extent is always stored contiguous (HDF5 chunks cannot be empty).
  Shape chunk;
  /// gzip (deflate) level 1-9 with the byte-shuffle filter; 0 = uncompressed. Needs chunked storage.
  int gzip_level = 0;

  /// Compressed storage with the given level (and chunk; empty = the default chunking above).
  static WriteOptions Gzip(int level, Shape chunk = {}) {
    WriteOptions o;
    o.chunk = std::move(chunk);
    o.gzip_level = level;
    return o;
  }
  /// Chunked, uncompressed storage.
  static WriteOptions Chunked(Shape chunk) {
    WriteOptions o;
    o.chunk = std::move(chunk);
    return o;
  }
};

/// The element type and shape of a stored dataset.
struct DatasetInfo {
  DType dtype = DType::kFloat32;
  Shape shape;
};

/// A dataset read into memory: row-major data with its shape.
template <class T>
struct Array {
  Shape shape;
  std::vector<T> data;
};

class File;

/// A group in an open file. Obtained from File (which is the root group "/") or from another Group.
class Group {
 public:
  /// The absolute path of this group in the file ("/" for the root, "/data/demo_3").
  const std::string& path() const;
  /// The path of the file on disk, as given to File::Open / File::Create.
  const std::string& file_path() const;

  /// Creates the group `path` and any missing intermediate groups. Throws if the group already exists.
  Group CreateGroup(const std::string& path) const;
  /// Opens the group `path`, creating it (and intermediates) if it does not exist.
  Group RequireGroup(const std::string& path) const;
  /// Opens an existing group; DataError naming the first missing component if it does not exist.
  Group OpenGroup(const std::string& path) const;

  /// Whether `path` names any object (group or dataset).
  bool Exists(const std::string& path) const;
  bool HasGroup(const std::string& path) const;
  bool HasDataset(const std::string& path) const;
  /// Names of the direct children (groups and datasets), in HDF5's order (ascending by name bytes, so
  /// "demo_10" comes before "demo_2": sort numerically yourself where it matters).
  std::vector<std::string> ListChildren() const;
  std::vector<std::string> ListGroups() const;
  std::vector<std::string> ListDatasets() const;

  /// Writes a new dataset of NumElements(shape) values read row-major from `data` (intermediate groups
  /// are created). Throws DataError if the name exists, if options are invalid (chunk rank or extents,
  /// gzip level) or if the write fails (disk full, read-only file).
  template <class T>
  void Write(const std::string& path, const T* data, const Shape& shape,
             const WriteOptions& options = {}) const;
  template <class T>
  void Write(const std::string& path, const std::vector<T>& data, const Shape& shape,
             const WriteOptions& options = {}) const;

  /// Element type and shape of an existing dataset (DataError if missing or of an unsupported type).
  DatasetInfo Info(const std::string& path) const;

  /// Reads a whole dataset of element type T (DataError if missing or of another element type). The second
  /// overload also checks the shape: the same rank as `expected`, and every extent equal where the expected
  /// one is >= 0 (-1 matches any extent); {} expects a scalar.
  template <class T>
  Array<T> Read(const std::string& path) const;
  template <class T>
  Array<T> Read(const std::string& path, const Shape& expected) const;
  /// Reads slices [first, first + count) of the first dimension (e.g. a few frames of an image stack).
  template <class T>
  Array<T> ReadRows(const std::string& path, int64_t first, int64_t count) const;

  /// A text dataset (UTF-8, fixed length; h5py reads it as bytes), e.g. a resolved YAML config.
  void WriteString(const std::string& path, const std::string& text) const;
  std::string ReadString(const std::string& path) const;

  /// Attributes of this group (of the file, on the root group). Setting an existing attribute replaces it.
  /// Strings are UTF-8, fixed length (at most kMaxStringAttributeBytes); numbers are float64 or int64
  /// scalars (what h5py writes for Python floats and ints).
  void SetStringAttribute(const std::string& name, const std::string& value) const;
  void SetDoubleAttribute(const std::string& name, double value) const;
  void SetIntAttribute(const std::string& name, int64_t value) const;
  bool HasAttribute(const std::string& name) const;
  /// Attribute names, sorted.
  std::vector<std::string> ListAttributes() const;
  /// DataError if the attribute is missing or of another kind. GetDouble accepts any numeric scalar;
  /// GetInt requires an integer one.
  std::string GetStringAttribute(const std::string& name) const;
  double GetDoubleAttribute(const std::string& name) const;
  int64_t GetIntAttribute(const std::string& name) const;

  class Impl;

 protected:
  explicit Group(std::shared_ptr<Impl> impl);
  std::shared_ptr<Impl> impl_;

 private:
  friend class File;
  // Children whose H5O_type_t is `type`.
  std::vector<std::string> ListOfType(int type) const;
};

/// An open HDF5 file; also its root group "/".
class File : public Group {
 public:
  /// Creates (or truncates) a file for writing. DataError if it cannot be created (missing directory,
  /// permissions).
  static File Create(const std::string& path);
  /// A new file held in memory (HDF5's core driver without a backing store): HDF5 itself never writes
  /// the disk, so a full disk cannot leave the library with a half-flushed file. CloseToImage returns its
  /// bytes, which the caller writes (atomically: core/atomic_file.h); destroyed without it, it is
  /// discarded. `name` (the file it will become) names the file in messages.
  static File CreateInMemory(const std::string& name);
  enum class Mode { kReadOnly, kReadWrite };
  /// Opens an existing file. DataError if it does not exist, is not an HDF5 file, or is truncated or
  /// corrupt. A file written through CloseToImage is checked against its whole-file digest before HDF5
  /// reads it (a verified file: its variable-length strings are read, see "Strings" above); opening it
  /// kReadWrite blanks the digest line (the file will no longer be the one it describes).
  /// A file without the digest line (h5py's, an older difftop's, one whose line was blanked) has its
  /// structure read first in a sandboxed child process (core/sandbox.h: 1 GiB over this process, 120 s),
  /// because HDF5 1.10's header decoders crash or allocate what a damaged size field claims before any
  /// check of ours runs (fuzz/hdf5_findings/): DataError if that child crashes, hangs, runs out of memory
  /// or cannot read the structure. The data itself is read here, checked by the readers.
  static File Open(const std::string& path, Mode mode = Mode::kReadOnly);

  /// Writes buffered data to disk.
  void Flush() const;
  /// Closes the file now (and with it every object opened through any of its handles), so that a
  /// failure to write the last buffered data is an error here (DataError: "is the disk full?") rather
  /// than lost in a destructor. The handles must not be used afterwards. Writers call it before they
  /// rename the finished file into place; a file not closed explicitly is closed when its last handle
  /// goes away, ignoring errors.
  void Close() const;
  /// For a file made by CreateInMemory: its complete bytes, then Close(): a 512-byte user block holding
  /// the whole-file digest line that Open checks before HDF5 reads anything, then the HDF5 image.
  std::string CloseToImage() const;

 private:
  explicit File(std::shared_ptr<Impl> impl) : Group(std::move(impl)) {}
};

}  // namespace difftop::h5
