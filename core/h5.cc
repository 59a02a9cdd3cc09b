#include "core/h5.h"

#include <H5Cpp.h>

#include <algorithm>
#include <bit>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <type_traits>

#include "core/digest.h"
#include "core/errors.h"
#include "core/sandbox.h"

namespace difftop::h5 {

struct FileState {
  std::string path;
  H5::H5File file;
  bool closed = false;
  // Whether HDF5 may read variable-length strings of this file: it was made here (Create,
  // CreateInMemory) or its whole-file digest was checked when it was opened. See ReadStoredString.
  bool verified = false;
  ~FileState();
};

class Group::Impl {
 public:
  std::shared_ptr<FileState> file;
  H5::Group group;
  std::string path;  // absolute, "/" for the root
};

namespace {

std::shared_ptr<Group::Impl> NewImpl(std::shared_ptr<FileState> file, H5::Group group, std::string path) {
  auto impl = std::make_shared<Group::Impl>();
  impl->file = std::move(file);
  impl->group = std::move(group);
  impl->path = std::move(path);
  return impl;
}

// HDF5's automatic error printing is per thread in a thread-safe build: turn it off in every thread that
// calls into the library, before the first call.
void Quiet() {
  thread_local bool quiet = false;
  if (!quiet) {
    H5::Exception::dontPrint();
    quiet = true;
  }
}

herr_t CollectError(unsigned /*n*/, const H5E_error2_t* err, void* data) {
  auto* out = static_cast<std::vector<std::string>*>(data);
  if (err->desc != nullptr && err->desc[0] != '\0') out->push_back(err->desc);
  return 0;
}

// The HDF5 error stack of this thread, most specific message first ("truncated file: eof = ...").
// H5Ewalk2 does not clear the stack, so call it first thing in a catch block.
std::string ErrorStackText() {
  std::vector<std::string> messages;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, CollectError, &messages);
  std::string out;
  for (std::size_t i = 0; i < messages.size() && i < 3; ++i) {
    if (i) out += "; ";
    out += messages[i];
  }
  return out.empty() ? "unknown HDF5 error" : out;
}

[[noreturn]] void Fail(const std::string& file, const std::string& object, const std::string& message) {
  throw DataError({file, 0, 0}, object + ": " + message);
}

[[noreturn]] void FailHdf(const std::string& file, const std::string& object, const std::string& what) {
  Fail(file, object, what + " (HDF5: " + ErrorStackText() + ")");
}

// ---- Checksums: every dataset carries the FNV-1a digest of its elements (little-endian bytes, row-major)
// or of its text in the attribute kChecksumAttribute; full reads verify it.

static_assert(std::endian::native == std::endian::little,
              "dataset checksums hash the little-endian element bytes as they lie in memory");

// ---- Strings. Written as fixed-length, NUL-padded UTF-8 (the bytes lie in the object header or the
// dataset's storage, never in the global heap). Variable-length strings (difftop before this change,
// h5py's default for str) are kept in the global heap, whose readers in HDF5 1.10 crash or hang on a
// damaged file (fuzz/hdf5_findings/README.md); they are read only from a file whose whole-file digest
// was checked (FileState::verified). The type is checked first: that reads only the object header.

// A fixed-length string type for `size` bytes of text (HDF5 types are at least one byte long).
H5::StrType FixedStringType(std::size_t size) {
  H5::StrType type(H5::PredType::C_S1, std::max<std::size_t>(size, 1));
  type.setStrpad(H5T_STR_NULLPAD);
  type.setCset(H5T_CSET_UTF8);
  return type;
}

// `text` padded to the size of FixedStringType(text.size()).
std::string FixedStringBytes(const std::string& text) { return text.empty() ? std::string(1, '\0') : text; }

// The text of a fixed-length string of `bytes` stored with `pad`: what precedes the first NUL for
// NUL-terminated strings, without trailing NULs (NUL-padded) or spaces (space-padded).
std::string TrimFixedString(std::string bytes, H5T_str_t pad) {
  if (pad == H5T_STR_NULLTERM) {
    bytes.resize(std::min(bytes.size(), bytes.find('\0')));
    return bytes;
  }
  const char fill = pad == H5T_STR_SPACEPAD ? ' ' : '\0';
  while (!bytes.empty() && bytes.back() == fill) bytes.pop_back();
  return bytes;
}

// Reads the scalar string of `obj` (an H5::Attribute or H5::DataSet of string class). `object` names it
// in messages ("/data@format", "/metadata/config_yaml"), `kind` is "attribute" or "text dataset".
template <class Object>
std::string ReadStoredString(const FileState& file, const std::string& object, const Object& obj,
                             const char* kind) {
  const H5::StrType type = obj.getStrType();
  const htri_t variable = H5Tis_variable_str(type.getId());
  if (variable < 0) FailHdf(file.path, object, std::string("cannot read the ") + kind + "'s string type");
  if (variable > 0) {
    if (!file.verified) {
      Fail(file.path, object,
           std::string(kind) +
               " is a variable-length string and the file has no difftop digest; HDF5 1.10 cannot read such "
               "strings safely from an unverified file (a damaged one crashes or hangs it). Re-save it with "
               "difftop (record the demonstrations with `difftop demos`, train the checkpoint with `difftop "
               "train`), or write fixed-length strings (h5py: np.bytes_ / dtype 'S')");
    }
    std::string out;
    if constexpr (std::is_same_v<Object, H5::Attribute>) {
      obj.read(type, out);
    } else {
      obj.read(out, type);
    }
    return out;
  }
  // A fixed-length string lies in the file: a size beyond the file's is a damaged type.
  const std::size_t size = type.getSize();
  hsize_t file_size = 0;
  if (H5Fget_filesize(file.file.getId(), &file_size) < 0 || size > file_size) {
    Fail(file.path, object,
         std::string(kind) + " claims a string of " + std::to_string(size) + " bytes, more than the file's " +
             std::to_string(file_size) + ": the file is corrupt");
  }
  std::string bytes(size, '\0');
  if constexpr (std::is_same_v<Object, H5::Attribute>) {
    obj.read(type, bytes.data());
  } else {
    obj.read(bytes.data(), type);
  }
  return TrimFixedString(std::move(bytes), type.getStrpad());
}

void WriteChecksum(const H5::DataSet& ds, uint64_t digest) {
  const std::string hex = Hex64(digest);
  const H5::StrType type = FixedStringType(hex.size());
  ds.createAttribute(kChecksumAttribute, type, H5::DataSpace(H5S_SCALAR)).write(type, hex.data());
}

// Throws DataError naming the dataset when it carries a checksum that `digest` does not match. Datasets
// without one (files written before checksums, or by other tools) are not checked.
void VerifyChecksum(const FileState& file, const std::string& object, const H5::DataSet& ds,
                    uint64_t digest) {
  if (!ds.attrExists(kChecksumAttribute)) return;
  const H5::Attribute a = ds.openAttribute(kChecksumAttribute);
  const std::string where = object + "@" + kChecksumAttribute;
  if (a.getTypeClass() != H5T_STRING) Fail(file.path, where, "attribute is numeric, expected text");
  if (a.getSpace().getSimpleExtentNpoints() != 1) {
    Fail(file.path, where, "attribute holds an array, expected a single value");
  }
  const std::string stored = ReadStoredString(file, where, a, "attribute");
  if (stored != Hex64(digest)) {
    Fail(
        file.path, object,
        std::string("checksum mismatch (attribute ") + kChecksumAttribute + " is " + stored +
            ", the data gives " + Hex64(digest) +
            "): the dataset is corrupt (damaged on disk or in a copy); record, train or copy the file again");
  }
}

std::vector<std::string> Split(const std::string& path) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : path) {
    if (c == '/') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

std::string JoinComponents(const std::vector<std::string>& comps, std::size_t n) {
  if (n == 0) return "/";
  std::string out;
  for (std::size_t i = 0; i < n; ++i) out += "/" + comps[i];
  return out;
}

// The components of `path` seen from the group at absolute path `base`.
std::vector<std::string> Resolve(const std::string& base, const std::string& path) {
  if (!path.empty() && path[0] == '/') return Split(path);
  return Split(base + "/" + path);
}

std::string ListForMessage(const std::vector<std::string>& names) {
  if (names.empty()) return "it is empty";
  std::string out = "it has: ";
  const std::size_t shown = std::min<std::size_t>(names.size(), 12);
  for (std::size_t i = 0; i < shown; ++i) out += (i ? ", " : "") + names[i];
  if (shown < names.size()) out += ", ... (" + std::to_string(names.size()) + " in all)";
  return out;
}

std::vector<std::string> ChildNames(const H5::Group& g) {
  std::vector<std::string> out;
  const hsize_t n = g.getNumObjs();
  out.reserve(n);
  for (hsize_t i = 0; i < n; ++i) out.push_back(g.getObjnameByIdx(i));
  return out;
}

std::string TypeWord(H5O_type_t t) {
  switch (t) {
    case H5O_TYPE_GROUP:
      return "a group";
    case H5O_TYPE_DATASET:
      return "a dataset";
    case H5O_TYPE_NAMED_DATATYPE:
      return "a named datatype";
    default:
      return "an object of unknown kind";
  }
}

// Walks `comps` from the root. Returns the parent group of the last component and sets *type to the
// last component's object type. Missing components (or intermediate non-groups) throw DataError naming
// `what` ("group", "dataset", "object").
struct Found {
  H5::Group parent;
  H5O_type_t type = H5O_TYPE_UNKNOWN;
  bool exists = false;
};

Found Walk(const FileState& file, const std::vector<std::string>& comps, bool throw_if_missing,
           const std::string& what) {
  Found f;
  H5::Group cur = file.file.openGroup("/");
  if (comps.empty()) {
    f.parent = cur;
    f.type = H5O_TYPE_GROUP;
    f.exists = true;
    return f;
  }
  for (std::size_t i = 0; i < comps.size(); ++i) {
    const bool last = i + 1 == comps.size();
    if (!cur.nameExists(comps[i])) {
      if (!throw_if_missing) return f;
      const std::string here = JoinComponents(comps, i);
      const std::string target = JoinComponents(comps, comps.size());
      std::string msg = "no such " + what;
      if (!last) msg += " ('" + comps[i] + "' is missing in " + here + ")";
      Fail(file.path, target, msg + "; " + here + " " + ListForMessage(ChildNames(cur)));
    }
    const H5O_type_t t = cur.childObjType(comps[i]);
    if (last) {
      f.parent = cur;
      f.type = t;
      f.exists = true;
      return f;
    }
    if (t != H5O_TYPE_GROUP) {
      if (!throw_if_missing) return f;
      Fail(file.path, JoinComponents(comps, comps.size()),
           "no such " + what + ": " + JoinComponents(comps, i + 1) + " is " + TypeWord(t) + ", not a group");
    }
    cur = cur.openGroup(comps[i]);
  }
  return f;
}

// Opens or creates the groups comps[0, n); `target` names the object being made, for messages.
H5::Group EnsureGroups(const FileState& file, const std::vector<std::string>& comps, std::size_t n,
                       const std::string& target) {
  H5::Group cur = file.file.openGroup("/");
  for (std::size_t i = 0; i < n; ++i) {
    if (cur.nameExists(comps[i])) {
      const H5O_type_t t = cur.childObjType(comps[i]);
      if (t != H5O_TYPE_GROUP) {
        Fail(file.path, target,
             "cannot create it: " + JoinComponents(comps, i + 1) + " is " + TypeWord(t) + ", not a group");
      }
      cur = cur.openGroup(comps[i]);
    } else {
      cur = cur.createGroup(comps[i]);
    }
  }
  return cur;
}

template <class T>
const H5::PredType& FileType() {
  if constexpr (std::is_same_v<T, float>) return H5::PredType::IEEE_F32LE;
  if constexpr (std::is_same_v<T, double>) return H5::PredType::IEEE_F64LE;
  if constexpr (std::is_same_v<T, int32_t>) return H5::PredType::STD_I32LE;
  if constexpr (std::is_same_v<T, int64_t>) return H5::PredType::STD_I64LE;
  if constexpr (std::is_same_v<T, uint8_t>) return H5::PredType::STD_U8LE;
}

template <class T>
const H5::PredType& MemType() {
  if constexpr (std::is_same_v<T, float>) return H5::PredType::NATIVE_FLOAT;
  if constexpr (std::is_same_v<T, double>) return H5::PredType::NATIVE_DOUBLE;
  if constexpr (std::is_same_v<T, int32_t>) return H5::PredType::NATIVE_INT32;
  if constexpr (std::is_same_v<T, int64_t>) return H5::PredType::NATIVE_INT64;
  if constexpr (std::is_same_v<T, uint8_t>) return H5::PredType::NATIVE_UINT8;
}

// Our DType of a stored dataset type, or a description of the unsupported type in *other.
bool ToDType(const H5::DataSet& ds, DType* out, std::string* other) {
  const H5T_class_t cls = ds.getTypeClass();
  const std::size_t size = ds.getDataType().getSize();
  if (cls == H5T_FLOAT) {
    if (size == 4) return *out = DType::kFloat32, true;
    if (size == 8) return *out = DType::kFloat64, true;
    *other = "float" + std::to_string(size * 8);
    return false;
  }
  if (cls == H5T_INTEGER) {
    const bool is_signed = ds.getIntType().getSign() != H5T_SGN_NONE;
    if (is_signed && size == 4) return *out = DType::kInt32, true;
    if (is_signed && size == 8) return *out = DType::kInt64, true;
    if (!is_signed && size == 1) return *out = DType::kUint8, true;
    *other = std::string(is_signed ? "int" : "uint") + std::to_string(size * 8);
    return false;
  }
  switch (cls) {
    case H5T_STRING:
      *other = "string";
      break;
    case H5T_COMPOUND:
      *other = "compound";
      break;
    case H5T_ENUM:
      *other = "enum (e.g. h5py bool)";
      break;
    default:
      *other = "HDF5 type class " + std::to_string(static_cast<int>(cls));
  }
  return false;
}

Shape ShapeOf(const H5::DataSpace& space) {
  const int rank = space.getSimpleExtentNdims();
  std::vector<hsize_t> dims(rank);
  if (rank > 0) space.getSimpleExtentDims(dims.data());
  return Shape(dims.begin(), dims.end());
}

// Opens the dataset at absolute components `comps`, throwing DataError if missing or not a dataset.
H5::DataSet OpenDataSet(const FileState& file, const std::vector<std::string>& comps) {
  const std::string abs = JoinComponents(comps, comps.size());
  if (comps.empty()) Fail(file.path, abs, "the root is a group, not a dataset");
  const Found f = Walk(file, comps, true, "dataset");
  if (f.type != H5O_TYPE_DATASET) Fail(file.path, abs, "is " + TypeWord(f.type) + ", expected a dataset");
  return f.parent.openDataSet(comps.back());
}

bool ShapeMatches(const Shape& found, const Shape& expected) {
  if (found.size() != expected.size()) return false;
  for (std::size_t i = 0; i < found.size(); ++i) {
    if (expected[i] >= 0 && expected[i] != found[i]) return false;
  }
  return true;
}

void CheckStringAttributeName(const std::string& file, const std::string& path, const std::string& name) {
  if (name.empty()) Fail(file, path, "an attribute name must not be empty");
}

}  // namespace

const char* DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kFloat32:
      return "float32";
    case DType::kFloat64:
      return "float64";
    case DType::kInt32:
      return "int32";
    case DType::kInt64:
      return "int64";
    case DType::kUint8:
      return "uint8";
  }
  return "?";
}

std::string ShapeToString(const Shape& shape) {
  std::string out = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) out += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) out += ",";
  return out + ")";
}

int64_t NumElements(const Shape& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

// ---------------------------------------------------------------------------------------------------
// File

namespace {

// Closing the file closes every object opened in it (H5F_CLOSE_STRONG), so no handle can keep a file
// open, unflushed, until the library shuts down at exit.
H5::FileAccPropList StrongClose() {
  H5::FileAccPropList fapl;
  fapl.setFcloseDegree(H5F_CLOSE_STRONG);
  return fapl;
}

// The whole-file digest. CloseToImage puts a user block of kUserBlock bytes in front of the HDF5 image
// (HDF5 skips it) holding a line that names the FNV-1a digest of every byte after it. Open
// checks that line before HDF5 reads anything, so a damaged file is refused by us rather than parsed by
// HDF5 (whose readers crash or hang on some corrupt metadata: fuzz/hdf5_findings/). The per-dataset
// digests still name the damaged dataset in files without the line (written on disk by File::Create,
// or by other programs).
constexpr std::size_t kUserBlock = 512;
constexpr char kDigestMagic[] = "DIFFTOP-FILE-DIGEST fnv1a64 ";
constexpr std::size_t kMagicSize = sizeof(kDigestMagic) - 1;

// "<magic><16 hex digits> bytes <size of the HDF5 image>\n", padded with zeros to the user block.
std::string DigestBlock(uint64_t digest, std::size_t size) {
  std::string block = kDigestMagic + Hex64(digest) + " bytes " + std::to_string(size) + "\n";
  block.resize(kUserBlock, '\0');
  return block;
}

// Checks the digest line of `path`, if it has one, and returns whether it had one: DataError naming the
// file when the bytes after the user block are fewer than it states (truncated) or do not match its
// digest (damaged). When `forget` is set (the file is about to be opened for writing, after which it is
// no longer the file the digest describes), the line is blanked once it has been checked.
bool CheckFileDigest(const std::string& path, bool forget) {
  std::ifstream in(path, std::ios::binary);
  std::string block(kUserBlock, '\0');
  if (!in.read(block.data(), kUserBlock) || block.compare(0, kMagicSize, kDigestMagic) != 0) return false;
  unsigned long long stored = 0;
  std::size_t size = 0;
  if (std::sscanf(block.c_str() + kMagicSize, "%16llx bytes %zu", &stored, &size) != 2) {
    Fail(path, "/", "the file's digest line is damaged: record or copy the file again");
  }
  uint64_t digest = kFnv1a64Offset;
  std::size_t read = 0;
  std::vector<char> buffer(std::size_t{1} << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    digest = Fnv1a64(buffer.data(), static_cast<std::size_t>(in.gcount()), digest);
    read += static_cast<std::size_t>(in.gcount());
  }
  if (read < size) {
    Fail(path, "/", "the file is truncated (" + std::to_string(read) + " of its " + std::to_string(size) +
                        " bytes after the user block): it was not completely written or copied; write or copy "
                        "it again");
  }
  if (read != size || digest != stored) {
    Fail(path, "/", "the file's digest does not match its bytes (stored " + Hex64(stored) + ", computed " +
                        Hex64(digest) + "): it was damaged after it was written; record or copy it again");
  }
  if (forget) {
    std::fstream out(path, std::ios::binary | std::ios::in | std::ios::out);
    const std::string blank(kUserBlock, '\0');
    if (!out.write(blank.data(), static_cast<std::streamsize>(blank.size()))) {
      Fail(path, "/", "cannot open the file for writing (its digest line could not be cleared)");
    }
  }
  return true;
}


// ---- The structure walk of a file without a digest (see File::Open). It touches, in a sandboxed child,
// everything of the file's metadata the readers can reach: every object header (H5Ovisit with all info),
// every attribute's message, type, shape and (unless it is variable-length: its bytes live in the global
// heap, which the readers refuse to read from such a file anyway) its value, and every dataset's type,
// shape, creation properties and chunk index. Dataset contents are not read here.
//
// What the walk looks for is what would take this process down: a crash, a hang, an allocation over the
// limit. HDF5 reports the last as an error of class H5E_RESOURCE or H5E_CANTALLOC ("memory allocation
// failed for on disk image buffer", from the header of fuzz/hdf5_findings/demo_header_alloc_4gib.h5); any other
// error is HDF5 refusing damaged metadata cleanly, which it will do in this process too, where the
// readers turn it into a DataError that names the object: the walk notes it, goes on with the next
// object where it can, and counts the file as safe to open.

struct WalkState {
  std::string object;  // the object being visited, for the message
  std::string out_of_memory;  // set when HDF5 failed to allocate: the object and HDF5's messages
};

herr_t FindResourceError(unsigned /*n*/, const H5E_error2_t* err, void* data) {
  if (err->maj_num == H5E_RESOURCE || err->min_num == H5E_CANTALLOC || err->min_num == H5E_NOSPACE) {
    *static_cast<bool*>(data) = true;
  }
  return 0;
}

// After a failed HDF5 call on the current object: records it if HDF5 ran out of memory. Returns 0 (go on
// with the next object) unless it did.
herr_t WalkFailed(WalkState* state, const std::string& what) {
  bool resource = false;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, FindResourceError, &resource);
  if (!resource) return 0;
  state->out_of_memory = state->object + ": " + what + " (HDF5: " + ErrorStackText() + ")";
  return -1;
}

// Closes an HDF5 identifier when it goes out of scope (the walk uses the C API).
struct IdCloser {
  hid_t id;
  herr_t (*close)(hid_t);
  ~IdCloser() {
    if (id >= 0) close(id);
  }
};

constexpr hsize_t kMaxWalkAttributeBytes = hsize_t{64} << 20;

herr_t WalkAttribute(hid_t location, const char* name, const H5A_info_t* /*info*/, void* data) {
  auto* state = static_cast<WalkState*>(data);
  const std::string where = state->object;
  state->object = where + "@" + name;
  const herr_t status = [&]() -> herr_t {
    const IdCloser attribute{H5Aopen(location, name, H5P_DEFAULT), H5Aclose};
    if (attribute.id < 0) return WalkFailed(state, "cannot open the attribute");
    const IdCloser type{H5Aget_type(attribute.id), H5Tclose};
    const IdCloser space{H5Aget_space(attribute.id), H5Sclose};
    if (type.id < 0 || space.id < 0) return WalkFailed(state, "cannot read the attribute's type or shape");
    const hssize_t points = H5Sget_simple_extent_npoints(space.id);
    const size_t element = H5Tget_size(type.id);
    const htri_t variable = H5Tis_variable_str(type.id);
    if (points <= 0 || element == 0 || variable != 0 || H5Tget_class(type.id) == H5T_VLEN) return 0;
    const hsize_t bytes = static_cast<hsize_t>(points) * element;
    if (bytes > kMaxWalkAttributeBytes) return 0;  // the readers check sizes before they read
    std::vector<char> value(static_cast<std::size_t>(bytes));
    if (H5Aread(attribute.id, type.id, value.data()) < 0) return WalkFailed(state, "cannot read the attribute");
    return 0;
  }();
  state->object = where;
  return status;
}

herr_t WalkDataset(hid_t dataset, WalkState* state) {
  const IdCloser type{H5Dget_type(dataset), H5Tclose};
  const IdCloser space{H5Dget_space(dataset), H5Sclose};
  const IdCloser plist{H5Dget_create_plist(dataset), H5Pclose};
  if (type.id < 0 || space.id < 0 || plist.id < 0) return WalkFailed(state, "cannot read the dataset's layout");
  if (H5Sget_simple_extent_npoints(space.id) < 0) return WalkFailed(state, "cannot read the dataset's shape");
  if (H5Pget_layout(plist.id) == H5D_CHUNKED) {
    hsize_t chunks = 0;
    if (H5Dget_num_chunks(dataset, space.id, &chunks) < 0) return WalkFailed(state, "cannot read the chunk index");
  }
  return 0;
}

herr_t WalkObject(hid_t root, const char* name, const H5O_info_t* /*info*/, void* data) {
  auto* state = static_cast<WalkState*>(data);
  state->object = std::string(name) == "." ? "/" : "/" + std::string(name);
  const IdCloser object{H5Oopen(root, name, H5P_DEFAULT), H5Oclose};
  if (object.id < 0) return WalkFailed(state, "cannot open the object");
  hsize_t index = 0;
  if (H5Aiterate2(object.id, H5_INDEX_NAME, H5_ITER_NATIVE, &index, WalkAttribute, state) < 0) {
    if (!state->out_of_memory.empty() || WalkFailed(state, "cannot list the attributes") < 0) return -1;
  }
  if (H5Iget_type(object.id) == H5I_DATASET) return WalkDataset(object.id, state);
  return 0;
}

// The walk itself (in the child): false, with `message` saying where, if HDF5 ran out of memory.
bool WalkStructure(const std::string& path, std::string* message) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  WalkState state{"/", ""};
  const IdCloser file{H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose};
  if (file.id < 0) {
    WalkFailed(&state, "cannot open the file");
  } else if (H5Ovisit2(file.id, H5_INDEX_NAME, H5_ITER_NATIVE, WalkObject, &state, H5O_INFO_ALL) < 0 &&
             state.out_of_memory.empty()) {
    WalkFailed(&state, "cannot list the file's objects");
  }
  *message = state.out_of_memory;
  return state.out_of_memory.empty();
}

// Reads the structure of a file that has no digest line in a sandboxed child (core/sandbox.h) before
// this process lets HDF5 near it: HDF5 1.10's object-header and attribute-message decoders crash, read
// out of bounds or allocate what a damaged size field claims (gigabytes) before any check of ours can run
// (fuzz/hdf5_findings/). DataError if the child crashed, hung or needed more memory than the limit.
constexpr SandboxLimits kWalkLimits{std::size_t{1} << 30, 120.0};

void CheckStructureInSandbox(const std::string& path) {
  const SandboxResult result = RunSandboxed([&](std::string* message) { return WalkStructure(path, message); },
                                            kWalkLimits);
  if (result.outcome == SandboxResult::kOk) return;
  std::string why = result.Describe(kWalkLimits);
  if (result.outcome == SandboxResult::kFailed) {
    why = "ran out of its " + std::to_string(kWalkLimits.extra_memory_bytes >> 20) + " MiB at " + why +
          ": a size in the file's headers asks for more";
  }
  Fail(path, "/",
       "HDF5 cannot read this file's structure safely (read first in a separate process, since the file has no "
       "difftop digest; HDF5 " + why +
           "): the file is damaged; write or copy it again (files difftop writes carry a digest and are checked "
           "by it instead)");
}

}  // namespace

FileState::~FileState() {
  if (closed) return;
  Quiet();
  try {
    file.close();
  } catch (const H5::Exception&) {
    // Already reported by the write that failed; see File::Close.
  }
}

File File::Create(const std::string& path) {
  Quiet();
  const std::filesystem::path p(path);
  const std::filesystem::path dir = p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    Fail(path, "/", "cannot create the file: directory '" + dir.string() + "' does not exist");
  }
  auto state = std::make_shared<FileState>();
  state->path = path;
  state->verified = true;  // everything in it is written here
  // Outside the try: closing a property list resets HDF5's error stack, which the catch reads.
  const H5::FileAccPropList fapl = StrongClose();
  try {
    state->file = H5::H5File(path, H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, fapl);
    return File(NewImpl(state, state->file.openGroup("/"), "/"));
  } catch (const H5::Exception&) {
    FailHdf(path, "/", "cannot create the file (is it open elsewhere, or the directory read-only?)");
  }
}

File File::CreateInMemory(const std::string& name) {
  Quiet();
  auto state = std::make_shared<FileState>();
  state->path = name;
  state->verified = true;
  H5::FileAccPropList fapl = StrongClose();
  fapl.setCore(size_t{4} << 20, false);  // grows by 4 MiB; no backing store: HDF5 never writes the disk
  try {
    state->file = H5::H5File(name, H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, fapl);
    return File(NewImpl(state, state->file.openGroup("/"), "/"));
  } catch (const H5::Exception&) {
    FailHdf(name, "/", "cannot create the file in memory");
  }
}

std::string File::CloseToImage() const {
  Quiet();
  FileState& state = *impl_->file;
  if (state.closed) Fail(state.path, "/", "the file is already closed");
  std::string image;
  try {
    state.file.flush(H5F_SCOPE_GLOBAL);
    const hid_t id = state.file.getId();
    const ssize_t size = H5Fget_file_image(id, nullptr, 0);
    if (size < 0) FailHdf(state.path, "/", "cannot take the file's image");
    image.resize(static_cast<std::size_t>(size));
    if (H5Fget_file_image(id, image.data(), image.size()) != size) {
      FailHdf(state.path, "/", "cannot take the file's image");
    }
  } catch (const H5::Exception&) {
    FailHdf(state.path, "/", "cannot take the file's image");
  }
  Close();
  // A user block in front of the HDF5 image: HDF5 looks for its signature at 0, 512, 1024, ... and takes
  // the offset where it finds it as the file's base address, so the addresses inside stay valid.
  return DigestBlock(Fnv1a64(image.data(), image.size()), image.size()) + image;
}

File File::Open(const std::string& path, Mode mode) {
  Quiet();
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) {
    Fail(path, "/", "no such file (check the path; relative paths are relative to the current directory)");
  }
  if (std::filesystem::is_directory(status)) Fail(path, "/", "is a directory, expected an HDF5 file");
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec && size == 0)
    Fail(path, "/", "the file is empty (0 bytes): not an HDF5 file; was it written completely?");
  const bool verified = CheckFileDigest(path, mode == Mode::kReadWrite);
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 == 0) {
    Fail(path, "/", "not an HDF5 file (no HDF5 signature found): is this the right file?");
  }
  if (!verified && is_hdf5 > 0) CheckStructureInSandbox(path);
  auto state = std::make_shared<FileState>();
  state->path = path;
  state->verified = verified;
  // Outside the try: closing a property list resets HDF5's error stack, which the catch reads.
  const H5::FileAccPropList fapl = StrongClose();
  try {
    state->file = H5::H5File(path, mode == Mode::kReadOnly ? H5F_ACC_RDONLY : H5F_ACC_RDWR,
                             H5::FileCreatPropList::DEFAULT, fapl);
    return File(NewImpl(state, state->file.openGroup("/"), "/"));
  } catch (const H5::Exception&) {
    const std::string detail = ErrorStackText();
    if (detail.find("truncated") != std::string::npos) {
      Fail(path, "/",
           "the file is truncated (HDF5: " + detail +
               "): it was not completely written or copied; write or copy it again");
    }
    Fail(path, "/",
         "cannot open the HDF5 file (HDF5: " + detail +
             "): is it corrupt, or open for writing in another program?");
  }
}

void File::Close() const {
  Quiet();
  FileState& state = *impl_->file;
  if (state.closed) return;
  state.closed = true;
  try {
    state.file.close();
  } catch (const H5::Exception&) {
    FailHdf(state.path, "/", "cannot finish writing the file (is the disk full?)");
  }
}

void File::Flush() const {
  Quiet();
  try {
    impl_->file->file.flush(H5F_SCOPE_GLOBAL);
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, "/", "cannot flush the file");
  }
}

// ---------------------------------------------------------------------------------------------------
// Group

Group::Group(std::shared_ptr<Impl> impl) : impl_(std::move(impl)) {}

const std::string& Group::path() const { return impl_->path; }
const std::string& Group::file_path() const { return impl_->file->path; }

Group Group::CreateGroup(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  const std::string abs = JoinComponents(comps, comps.size());
  try {
    if (comps.empty()) Fail(impl_->file->path, abs, "cannot create the root group: it always exists");
    if (Walk(*impl_->file, comps, false, "group").exists) {
      Fail(impl_->file->path, abs,
           "cannot create the group: it already exists (use RequireGroup to reuse it)");
    }
    return Group(NewImpl(impl_->file, EnsureGroups(*impl_->file, comps, comps.size(), abs), abs));
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, abs, "cannot create the group (is the file open read-only?)");
  }
}

Group Group::RequireGroup(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  const std::string abs = JoinComponents(comps, comps.size());
  try {
    return Group(NewImpl(impl_->file, EnsureGroups(*impl_->file, comps, comps.size(), abs), abs));
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, abs, "cannot open or create the group (is the file open read-only?)");
  }
}

Group Group::OpenGroup(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  const std::string abs = JoinComponents(comps, comps.size());
  try {
    const Found f = Walk(*impl_->file, comps, true, "group");
    if (f.type != H5O_TYPE_GROUP)
      Fail(impl_->file->path, abs, "is " + TypeWord(f.type) + ", expected a group");
    return Group(NewImpl(impl_->file, comps.empty() ? f.parent : f.parent.openGroup(comps.back()), abs));
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, abs, "cannot open the group");
  }
}

bool Group::Exists(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  try {
    return Walk(*impl_->file, comps, false, "object").exists;
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, JoinComponents(comps, comps.size()), "cannot look up the object");
  }
}

bool Group::HasGroup(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  try {
    const Found f = Walk(*impl_->file, comps, false, "group");
    return f.exists && f.type == H5O_TYPE_GROUP;
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, JoinComponents(comps, comps.size()), "cannot look up the group");
  }
}

bool Group::HasDataset(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  try {
    const Found f = Walk(*impl_->file, comps, false, "dataset");
    return f.exists && f.type == H5O_TYPE_DATASET;
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, JoinComponents(comps, comps.size()), "cannot look up the dataset");
  }
}

std::vector<std::string> Group::ListChildren() const {
  Quiet();
  try {
    return ChildNames(impl_->group);
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, impl_->path, "cannot list the group");
  }
}

std::vector<std::string> Group::ListGroups() const { return ListOfType(H5O_TYPE_GROUP); }

std::vector<std::string> Group::ListDatasets() const { return ListOfType(H5O_TYPE_DATASET); }

std::vector<std::string> Group::ListOfType(int type) const {
  Quiet();
  try {
    std::vector<std::string> out;
    for (const std::string& name : ChildNames(impl_->group)) {
      if (impl_->group.childObjType(name) == static_cast<H5O_type_t>(type)) out.push_back(name);
    }
    return out;
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, impl_->path, "cannot list the group");
  }
}

template <class T>
void Group::Write(const std::string& path, const T* data, const Shape& shape,
                  const WriteOptions& options) const {
  Quiet();
  const std::string& file = impl_->file->path;
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  const std::string abs = JoinComponents(comps, comps.size());
  if (comps.empty()) Fail(file, abs, "cannot write a dataset at the root group");
  for (int64_t d : shape) {
    if (d < 0)
      Fail(file, abs, "cannot write a dataset of shape " + ShapeToString(shape) + ": negative extent");
  }
  const int64_t n = NumElements(shape);
  if (n > 0 && data == nullptr) Fail(file, abs, "no data given for shape " + ShapeToString(shape));
  if (options.gzip_level < 0 || options.gzip_level > 9) {
    Fail(file, abs, "gzip_level must be in [0, 9], got " + std::to_string(options.gzip_level));
  }
  try {
    const H5::Group parent = EnsureGroups(*impl_->file, comps, comps.size() - 1, abs);
    if (parent.nameExists(comps.back())) {
      Fail(file, abs,
           "cannot write the dataset: the name already exists (datasets are written once; use a new name "
           "or a new file)");
    }
    const int rank = static_cast<int>(shape.size());
    const std::vector<hsize_t> dims(shape.begin(), shape.end());
    const H5::DataSpace space = rank == 0 ? H5::DataSpace(H5S_SCALAR) : H5::DataSpace(rank, dims.data());
    H5::DSetCreatPropList plist;
    const bool want_chunks = !options.chunk.empty() || options.gzip_level > 0;
    if (want_chunks && n > 0) {
      if (rank == 0) Fail(file, abs, "a scalar dataset cannot be chunked or compressed");
      Shape chunk = options.chunk;
      if (chunk.empty()) {
        const int64_t row_bytes = NumElements(Shape(shape.begin() + 1, shape.end())) * int64_t{sizeof(T)};
        const int64_t rows =
            std::clamp<int64_t>((int64_t{256} << 10) / std::max<int64_t>(row_bytes, 1), 1, shape[0]);
        chunk = shape;
        chunk[0] = rows;
      }
      if (chunk.size() != shape.size()) {
        Fail(file, abs,
             "chunk " + ShapeToString(chunk) + " must have the rank of the shape " + ShapeToString(shape));
      }
      for (std::size_t i = 0; i < chunk.size(); ++i) {
        if (chunk[i] < 1 || chunk[i] > shape[i]) {
          Fail(file, abs,
               "chunk " + ShapeToString(chunk) + " must lie within 1 and the shape " + ShapeToString(shape));
        }
      }
      const std::vector<hsize_t> cdims(chunk.begin(), chunk.end());
      plist.setChunk(rank, cdims.data());
      if (options.gzip_level > 0) {
        if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0) {
          Fail(file, abs,
               "gzip compression is not available in this HDF5 library; write with gzip_level = 0");
        }
        plist.setShuffle();
        plist.setDeflate(static_cast<unsigned>(options.gzip_level));
      }
    }
    H5::DataSet ds = parent.createDataSet(comps.back(), FileType<T>(), space, plist);
    if (n > 0) ds.write(data, MemType<T>());
    WriteChecksum(ds, Fnv1a64(data, static_cast<std::size_t>(n) * sizeof(T)));
  } catch (const H5::Exception&) {
    FailHdf(file, abs, "cannot write the dataset (is the file open read-only, or the disk full?)");
  }
}

template <class T>
void Group::Write(const std::string& path, const std::vector<T>& data, const Shape& shape,
                  const WriteOptions& options) const {
  if (static_cast<int64_t>(data.size()) != NumElements(shape)) {
    const std::vector<std::string> comps = Resolve(impl_->path, path);
    Fail(impl_->file->path, JoinComponents(comps, comps.size()),
         "cannot write " + std::to_string(data.size()) + " values as shape " + ShapeToString(shape) + " (" +
             std::to_string(NumElements(shape)) + " values)");
  }
  Write<T>(path, data.data(), shape, options);
}

DatasetInfo Group::Info(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  const std::string abs = JoinComponents(comps, comps.size());
  try {
    const H5::DataSet ds = OpenDataSet(*impl_->file, comps);
    DatasetInfo info;
    std::string other;
    if (!ToDType(ds, &info.dtype, &other)) {
      Fail(impl_->file->path, abs,
           "dataset has element type " + other +
               ", which difftop does not read (use float32, float64, int32, "
               "int64 or uint8)");
    }
    info.shape = ShapeOf(ds.getSpace());
    return info;
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, abs, "cannot read the dataset's type and shape");
  }
}

namespace {

template <class T>
Array<T> ReadDataset(const FileState& file, const std::vector<std::string>& comps, const Shape* expected,
                     const int64_t* first, const int64_t* count) {
  const std::string abs = JoinComponents(comps, comps.size());
  try {
    const H5::DataSet ds = OpenDataSet(file, comps);
    DType dtype;
    std::string other;
    if (!ToDType(ds, &dtype, &other)) {
      Fail(file.path, abs,
           std::string("dataset has element type ") + other + ", expected " + DTypeName(DTypeOf<T>()));
    }
    if (dtype != DTypeOf<T>()) {
      Fail(file.path, abs,
           std::string("dataset has element type ") + DTypeName(dtype) + ", expected " +
               DTypeName(DTypeOf<T>()) + " (write it with that type, e.g. numpy a.astype(np." +
               DTypeName(DTypeOf<T>()) + "))");
    }
    H5::DataSpace space = ds.getSpace();
    const Shape shape = ShapeOf(space);
    if (expected != nullptr && !ShapeMatches(shape, *expected)) {
      Fail(file.path, abs,
           "dataset has shape " + ShapeToString(shape) + ", expected " + ShapeToString(*expected) +
               " (-1 = any extent)");
    }
    Array<T> out;
    out.shape = shape;
    if (first != nullptr) {
      if (shape.empty()) Fail(file.path, abs, "cannot read rows of a scalar dataset");
      if (*first < 0 || *count < 0 || *first + *count > shape[0]) {
        Fail(file.path, abs,
             "rows [" + std::to_string(*first) + ", " + std::to_string(*first + *count) +
                 ") are out of range for shape " + ShapeToString(shape));
      }
      out.shape[0] = *count;
    }
    out.data.resize(static_cast<std::size_t>(NumElements(out.shape)));
    if (out.data.empty()) {
      if (first == nullptr) VerifyChecksum(file, abs, ds, Fnv1a64(nullptr, 0));
      return out;
    }
    if (first != nullptr) {
      std::vector<hsize_t> start(shape.size(), 0), cnt(out.shape.begin(), out.shape.end());
      start[0] = static_cast<hsize_t>(*first);
      space.selectHyperslab(H5S_SELECT_SET, cnt.data(), start.data());
      const H5::DataSpace mem(static_cast<int>(cnt.size()), cnt.data());
      ds.read(out.data.data(), MemType<T>(), mem, space);
    } else {
      ds.read(out.data.data(), MemType<T>());
      VerifyChecksum(file, abs, ds, Fnv1a64(out.data.data(), out.data.size() * sizeof(T)));
    }
    return out;
  } catch (const H5::Exception&) {
    FailHdf(file.path, abs, "cannot read the dataset (is the file corrupt?)");
  }
}

}  // namespace

template <class T>
Array<T> Group::Read(const std::string& path) const {
  Quiet();
  return ReadDataset<T>(*impl_->file, Resolve(impl_->path, path), nullptr, nullptr, nullptr);
}

template <class T>
Array<T> Group::Read(const std::string& path, const Shape& expected) const {
  Quiet();
  return ReadDataset<T>(*impl_->file, Resolve(impl_->path, path), &expected, nullptr, nullptr);
}

template <class T>
Array<T> Group::ReadRows(const std::string& path, int64_t first, int64_t count) const {
  Quiet();
  return ReadDataset<T>(*impl_->file, Resolve(impl_->path, path), nullptr, &first, &count);
}

void Group::WriteString(const std::string& path, const std::string& text) const {
  Quiet();
  const std::string& file = impl_->file->path;
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  const std::string abs = JoinComponents(comps, comps.size());
  if (comps.empty()) Fail(file, abs, "cannot write a dataset at the root group");
  try {
    const H5::Group parent = EnsureGroups(*impl_->file, comps, comps.size() - 1, abs);
    if (parent.nameExists(comps.back())) {
      Fail(file, abs, "cannot write the text: the name already exists (use a new name or a new file)");
    }
    const H5::StrType type = FixedStringType(text.size());
    H5::DataSet ds = parent.createDataSet(comps.back(), type, H5::DataSpace(H5S_SCALAR));
    ds.write(FixedStringBytes(text).data(), type);
    WriteChecksum(ds, Fnv1a64(text));
  } catch (const H5::Exception&) {
    FailHdf(file, abs, "cannot write the text dataset (is the file open read-only?)");
  }
}

std::string Group::ReadString(const std::string& path) const {
  Quiet();
  const std::vector<std::string> comps = Resolve(impl_->path, path);
  const std::string abs = JoinComponents(comps, comps.size());
  try {
    const H5::DataSet ds = OpenDataSet(*impl_->file, comps);
    if (ds.getTypeClass() != H5T_STRING) Fail(impl_->file->path, abs, "dataset is numeric, expected text");
    if (ds.getSpace().getSimpleExtentNpoints() != 1) {
      Fail(impl_->file->path, abs, "text dataset must hold one string (a scalar), found an array");
    }
    const std::string out = ReadStoredString(*impl_->file, abs, ds, "text dataset");
    VerifyChecksum(*impl_->file, abs, ds, Fnv1a64(out));
    return out;
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, abs, "cannot read the text dataset");
  }
}

namespace {

H5::Attribute NewAttribute(const H5::Group& g, const std::string& name, const H5::DataType& type) {
  if (g.attrExists(name)) g.removeAttr(name);
  return g.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
}

// "<group path>@<attribute>" names an attribute in messages.
std::string AttrPath(const std::string& group, const std::string& name) { return group + "@" + name; }

H5::Attribute OpenAttribute(const H5::Group& h5, const std::string& name, const std::string& file,
                            const std::string& group_path) {
  if (!h5.attrExists(name)) {
    std::vector<std::string> names;
    for (int i = 0; i < h5.getNumAttrs(); ++i)
      names.push_back(h5.openAttribute(static_cast<unsigned>(i)).getName());
    std::sort(names.begin(), names.end());
    Fail(file, AttrPath(group_path, name), "no such attribute; " + group_path + " " + ListForMessage(names));
  }
  H5::Attribute a = h5.openAttribute(name);
  if (a.getSpace().getSimpleExtentNpoints() != 1) {
    Fail(file, AttrPath(group_path, name), "attribute holds an array, expected a single value");
  }
  return a;
}

}  // namespace

void Group::SetStringAttribute(const std::string& name, const std::string& value) const {
  Quiet();
  CheckStringAttributeName(impl_->file->path, impl_->path, name);
  if (value.size() > kMaxStringAttributeBytes) {
    Fail(impl_->file->path, AttrPath(impl_->path, name),
         "cannot write the attribute: its value is " + std::to_string(value.size()) +
             " bytes, more than the " + std::to_string(kMaxStringAttributeBytes) +
             " a string attribute holds (HDF5 keeps it in the group's object header); store the text as a "
             "text dataset (WriteString)");
  }
  try {
    const H5::StrType type = FixedStringType(value.size());
    NewAttribute(impl_->group, name, type).write(type, FixedStringBytes(value).data());
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, AttrPath(impl_->path, name), "cannot write the attribute");
  }
}

void Group::SetDoubleAttribute(const std::string& name, double value) const {
  Quiet();
  CheckStringAttributeName(impl_->file->path, impl_->path, name);
  try {
    NewAttribute(impl_->group, name, H5::PredType::IEEE_F64LE).write(H5::PredType::NATIVE_DOUBLE, &value);
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, AttrPath(impl_->path, name), "cannot write the attribute");
  }
}

void Group::SetIntAttribute(const std::string& name, int64_t value) const {
  Quiet();
  CheckStringAttributeName(impl_->file->path, impl_->path, name);
  try {
    NewAttribute(impl_->group, name, H5::PredType::STD_I64LE).write(H5::PredType::NATIVE_INT64, &value);
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, AttrPath(impl_->path, name), "cannot write the attribute");
  }
}

bool Group::HasAttribute(const std::string& name) const {
  Quiet();
  try {
    return impl_->group.attrExists(name);
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, AttrPath(impl_->path, name), "cannot look up the attribute");
  }
}

std::vector<std::string> Group::ListAttributes() const {
  Quiet();
  try {
    std::vector<std::string> names;
    for (int i = 0; i < impl_->group.getNumAttrs(); ++i) {
      names.push_back(impl_->group.openAttribute(static_cast<unsigned>(i)).getName());
    }
    std::sort(names.begin(), names.end());
    return names;
  } catch (const H5::Exception&) {
    FailHdf(impl_->file->path, impl_->path, "cannot list the attributes");
  }
}

std::string Group::GetStringAttribute(const std::string& name) const {
  Quiet();
  const std::string& file = impl_->file->path;
  try {
    H5::Attribute a = OpenAttribute(impl_->group, name, file, impl_->path);
    if (a.getTypeClass() != H5T_STRING)
      Fail(file, AttrPath(impl_->path, name), "attribute is numeric, expected text");
    return ReadStoredString(*impl_->file, AttrPath(impl_->path, name), a, "attribute");
  } catch (const H5::Exception&) {
    FailHdf(file, AttrPath(impl_->path, name), "cannot read the attribute");
  }
}

double Group::GetDoubleAttribute(const std::string& name) const {
  Quiet();
  const std::string& file = impl_->file->path;
  try {
    H5::Attribute a = OpenAttribute(impl_->group, name, file, impl_->path);
    const H5T_class_t cls = a.getTypeClass();
    if (cls != H5T_FLOAT && cls != H5T_INTEGER) {
      Fail(file, AttrPath(impl_->path, name), "attribute is not a number (it is text or another kind)");
    }
    double out = 0.0;
    a.read(H5::PredType::NATIVE_DOUBLE, &out);
    return out;
  } catch (const H5::Exception&) {
    FailHdf(file, AttrPath(impl_->path, name), "cannot read the attribute");
  }
}

int64_t Group::GetIntAttribute(const std::string& name) const {
  Quiet();
  const std::string& file = impl_->file->path;
  try {
    H5::Attribute a = OpenAttribute(impl_->group, name, file, impl_->path);
    if (a.getTypeClass() != H5T_INTEGER) {
      Fail(file, AttrPath(impl_->path, name),
           "attribute is not an integer (it is a float, text or another kind)");
    }
    int64_t out = 0;
    a.read(H5::PredType::NATIVE_INT64, &out);
    return out;
  } catch (const H5::Exception&) {
    FailHdf(file, AttrPath(impl_->path, name), "cannot read the attribute");
  }
}

#define DIFFTOP_H5_INSTANTIATE(T)                                                                       \
  template void Group::Write<T>(const std::string&, const T*, const Shape&, const WriteOptions&) const; \
  template void Group::Write<T>(const std::string&, const std::vector<T>&, const Shape&,                \
                                const WriteOptions&) const;                                             \
  template Array<T> Group::Read<T>(const std::string&) const;                                           \
  template Array<T> Group::Read<T>(const std::string&, const Shape&) const;                             \
  template Array<T> Group::ReadRows<T>(const std::string&, int64_t, int64_t) const;

DIFFTOP_H5_INSTANTIATE(float)
DIFFTOP_H5_INSTANTIATE(double)
DIFFTOP_H5_INSTANTIATE(int32_t)
DIFFTOP_H5_INSTANTIATE(int64_t)
DIFFTOP_H5_INSTANTIATE(uint8_t)
#undef DIFFTOP_H5_INSTANTIATE

}  // namespace difftop::h5
