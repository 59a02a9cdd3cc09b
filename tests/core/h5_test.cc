#include "core/h5.h"

#include <H5Cpp.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/digest.h"
#include "core/errors.h"
#include "core/paths.h"
#include "tests/core/scratch_dir_testing.h"

namespace difftop::h5 {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::StartsWith;

using H5Test = difftop::testing::ScratchDirTest;

// The DataError message of `f()`, or "" if it did not throw one.
template <class F>
std::string ErrorOf(F f) {
  return difftop::testing::ErrorOf<DataError>(f);
}

TEST_F(H5Test, RoundTripsEveryTypeWithShape) {
  const std::string path = Path("a.h5");
  {
    File f = File::Create(path);
    f.Write<float>("f32", std::vector<float>{1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.0f}, {2, 3});
    f.Write<double>("g/f64", std::vector<double>{0.1, 0.2}, {2});
    f.Write<int32_t>("g/h/i32", std::vector<int32_t>{-7}, {});
    f.Write<int64_t>("i64", std::vector<int64_t>{int64_t{1} << 40, -3}, {1, 2, 1});
    f.Write<uint8_t>("u8", std::vector<uint8_t>{0, 128, 255}, {3});
    f.Write<float>("empty", std::vector<float>{}, {0, 4});
  }
  File f = File::Open(path);
  const Array<float> a = f.Read<float>("f32", {2, 3});
  EXPECT_THAT(a.shape, ElementsAre(2, 3));
  EXPECT_THAT(a.data, ElementsAre(1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.0f));
  EXPECT_THAT(f.Read<double>("/g/f64").data, ElementsAre(0.1, 0.2));
  const Array<int32_t> s = f.OpenGroup("g").Read<int32_t>("h/i32", {});
  EXPECT_TRUE(s.shape.empty());
  EXPECT_THAT(s.data, ElementsAre(-7));
  EXPECT_THAT(f.Read<int64_t>("i64", {-1, 2, 1}).data, ElementsAre(int64_t{1} << 40, -3));
  EXPECT_THAT(f.Read<uint8_t>("u8").data, ElementsAre(0, 128, 255));
  const Array<float> e = f.Read<float>("empty");
  EXPECT_THAT(e.shape, ElementsAre(0, 4));
  EXPECT_TRUE(e.data.empty());
  const DatasetInfo info = f.Info("i64");
  EXPECT_EQ(info.dtype, DType::kInt64);
  EXPECT_THAT(info.shape, ElementsAre(1, 2, 1));
}

TEST_F(H5Test, GroupsNestAndList) {
  const std::string path = Path("g.h5");
  {
    File f = File::Create(path);
    Group data = f.CreateGroup("data");
    for (int i = 0; i < 3; ++i) data.CreateGroup("demo_" + std::to_string(i) + "/obs");
    data.Write<float>("demo_0/actions", std::vector<float>(8, 0.0f), {2, 4});
    EXPECT_EQ(data.OpenGroup("demo_1/obs").path(), "/data/demo_1/obs");
    EXPECT_EQ(data.RequireGroup("demo_1").path(), "/data/demo_1");
    EXPECT_EQ(data.RequireGroup("demo_9/x").path(), "/data/demo_9/x");
  }
  const File f = File::Open(path);
  EXPECT_EQ(f.path(), "/");
  EXPECT_EQ(f.file_path(), path);
  EXPECT_THAT(f.OpenGroup("data").ListGroups(), ElementsAre("demo_0", "demo_1", "demo_2", "demo_9"));
  EXPECT_THAT(f.OpenGroup("/data/demo_0").ListChildren(), ElementsAre("actions", "obs"));
  EXPECT_THAT(f.OpenGroup("/data/demo_0").ListDatasets(), ElementsAre("actions"));
  EXPECT_TRUE(f.Exists("data/demo_0/actions"));
  EXPECT_TRUE(f.HasDataset("data/demo_0/actions"));
  EXPECT_FALSE(f.HasGroup("data/demo_0/actions"));
  EXPECT_TRUE(f.HasGroup("data/demo_2/obs"));
  EXPECT_FALSE(f.Exists("data/demo_7/obs"));
  EXPECT_FALSE(f.Exists("data/demo_0/actions/deeper"));
}

TEST_F(H5Test, CompressedChunkedImagesRoundTripAndReadRows) {
  const std::string path = Path("img.h5");
  const int64_t t = 5, h = 16, w = 12;
  std::vector<uint8_t> rgb(t * h * w * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 7) % 251);
  {
    File f = File::Create(path);
    f.Write<uint8_t>("rgb", rgb, {t, h, w, 3}, WriteOptions::Gzip(4));
    f.Write<uint8_t>("rgb_chunked", rgb, {t, h, w, 3}, WriteOptions::Gzip(1, {1, h, w, 3}));
  }
  const File f = File::Open(path);
  EXPECT_EQ(f.Read<uint8_t>("rgb", {t, h, w, 3}).data, rgb);
  const Array<uint8_t> rows = f.ReadRows<uint8_t>("rgb_chunked", 2, 2);
  EXPECT_THAT(rows.shape, ElementsAre(2, h, w, 3));
  EXPECT_EQ(rows.data, std::vector<uint8_t>(rgb.begin() + 2 * h * w * 3, rgb.begin() + 4 * h * w * 3));
  EXPECT_THAT(ErrorOf([&] { f.ReadRows<uint8_t>("rgb", 4, 2); }),
              HasSubstr("rgb: rows [4, 6) are out of range for shape (5, 16, 12, 3)"));
}

TEST_F(H5Test, AttributesAndText) {
  const std::string path = Path("attr.h5");
  {
    File f = File::Create(path);
    f.SetStringAttribute("env", "push_t");
    f.SetDoubleAttribute("dt", 0.1);
    f.SetIntAttribute("episodes", 12);
    f.SetIntAttribute("episodes", 13);  // replaces
    f.CreateGroup("data").SetStringAttribute("note", "ünïcode");
    f.WriteString("config", "a: 1\nb: [2, 3]\n");
  }
  const File f = File::Open(path);
  EXPECT_EQ(f.GetStringAttribute("env"), "push_t");
  EXPECT_EQ(f.GetDoubleAttribute("dt"), 0.1);
  EXPECT_EQ(f.GetIntAttribute("episodes"), 13);
  EXPECT_EQ(f.GetDoubleAttribute("episodes"), 13.0);
  EXPECT_EQ(f.OpenGroup("data").GetStringAttribute("note"), "ünïcode");
  EXPECT_TRUE(f.HasAttribute("dt"));
  EXPECT_FALSE(f.HasAttribute("nope"));
  EXPECT_THAT(f.ListAttributes(), ElementsAre("dt", "env", "episodes"));
  EXPECT_EQ(f.ReadString("config"), "a: 1\nb: [2, 3]\n");
  EXPECT_THAT(ErrorOf([&] { f.GetIntAttribute("dt"); }),
              HasSubstr(path + ": /@dt: attribute is not an integer"));
  EXPECT_THAT(ErrorOf([&] { f.GetDoubleAttribute("env"); }), HasSubstr("/@env: attribute is not a number"));
  EXPECT_THAT(ErrorOf([&] { f.GetStringAttribute("dt"); }),
              HasSubstr("/@dt: attribute is numeric, expected text"));
  EXPECT_THAT(ErrorOf([&] { f.GetStringAttribute("seed"); }),
              HasSubstr("/@seed: no such attribute; / it has: dt, env, episodes"));
  EXPECT_THAT(ErrorOf([&] { f.ReadString("data"); }), HasSubstr("/data: is a group, expected a dataset"));
}

// ---- Strings as other writers store them, written with HDF5's C API: h5py keeps a Python str as a
// variable-length string (in the global heap) and np.bytes_ as a fixed-length NUL-padded one; other tools
// write NUL-terminated or space-padded ones.

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

// A scalar string type: variable-length, or fixed at `size` bytes with padding `pad`.
hid_t StringType(bool variable, std::size_t size, H5T_str_t pad) {
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, variable ? H5T_VARIABLE : size);
  H5Tset_strpad(type, pad);
  return type;
}

// Writes `text` to the attribute or dataset `id` (`is_attribute`) of string type `type`.
void WriteText(hid_t id, bool is_attribute, hid_t type, const std::string& text) {
  std::string fixed;
  const void* buffer = nullptr;
  const char* pointer = text.c_str();
  if (H5Tis_variable_str(type) > 0) {
    buffer = &pointer;
  } else {
    const char fill = H5Tget_strpad(type) == H5T_STR_SPACEPAD ? ' ' : '\0';
    fixed = text;
    fixed.resize(H5Tget_size(type), fill);
    buffer = fixed.data();
  }
  ASSERT_GE(
      is_attribute ? H5Awrite(id, type, buffer) : H5Dwrite(id, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer),
      0);
}

// A file as another tool writes it, every string of the kind `variable` / `pad`: the root attribute "note"
// and the text dataset "config" hold `text`; the float dataset "x" carries its (correct) checksum
// attribute as such a string.
void WriteForeignFile(const std::string& path, bool variable, H5T_str_t pad, const std::string& text) {
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  const hid_t scalar = H5Screate(H5S_SCALAR);
  const hid_t type = StringType(variable, text.size() + 2, pad);
  const hid_t note = H5Acreate2(file, "note", type, scalar, H5P_DEFAULT, H5P_DEFAULT);
  WriteText(note, true, type, text);
  const hid_t config = H5Dcreate2(file, "config", type, scalar, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  WriteText(config, false, type, text);
  const std::vector<float> x = {1.0f, 2.0f};
  const hsize_t dims[1] = {2};
  const hid_t space = H5Screate_simple(1, dims, nullptr);
  const hid_t ds = H5Dcreate2(file, "x", H5T_IEEE_F32LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Dwrite(ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, x.data());
  const std::string hex = Hex64(Fnv1a64(x.data(), x.size() * sizeof(float)));
  const hid_t hex_type = StringType(variable, hex.size(), pad);
  const hid_t checksum = H5Acreate2(ds, kChecksumAttribute, hex_type, scalar, H5P_DEFAULT, H5P_DEFAULT);
  WriteText(checksum, true, hex_type, hex);
  for (hid_t a : {note, checksum}) H5Aclose(a);
  for (hid_t d : {config, ds}) H5Dclose(d);
  for (hid_t t : {type, hex_type}) H5Tclose(t);
  for (hid_t sp : {scalar, space}) H5Sclose(sp);
  ASSERT_GE(H5Fclose(file), 0);
}

// Whether the string at `object` (a dataset, or "<object>@<attribute>") of the file at `path` is stored
// variable-length, as HDF5 reports it.
bool IsVariableString(const std::string& path, const std::string& object) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  EXPECT_GE(file, 0) << path;
  const std::size_t at = object.find('@');
  hid_t type = -1;
  if (at == std::string::npos) {
    const hid_t ds = H5Dopen2(file, object.c_str(), H5P_DEFAULT);
    type = H5Dget_type(ds);
    H5Dclose(ds);
  } else {
    const hid_t a = H5Aopen_by_name(file, object.substr(0, at).c_str(), object.substr(at + 1).c_str(),
                                    H5P_DEFAULT, H5P_DEFAULT);
    type = H5Aget_type(a);
    H5Aclose(a);
  }
  EXPECT_EQ(H5Tget_class(type), H5T_STRING) << object;
  const bool variable = H5Tis_variable_str(type) > 0;
  H5Tclose(type);
  H5Fclose(file);
  return variable;
}

TEST_F(H5Test, StringsAreWrittenFixedLength) {
  const std::string on_disk = Path("disk.h5"), in_memory = Path("memory.h5");
  for (const std::string& path : {on_disk, in_memory}) {
    File f = path == on_disk ? File::Create(path) : File::CreateInMemory(path);
    f.SetStringAttribute("note", "ünïcode");
    f.SetStringAttribute("empty", "");
    f.SetStringAttribute("spaces", " a  ");
    f.WriteString("config", "a: 1\n");
    f.WriteString("blank", "");
    f.Write<float>("x", std::vector<float>{1.0f}, {1});
    if (path == in_memory) {
      WriteBytes(path, f.CloseToImage());
    } else {
      f.Close();
    }
    for (const char* object : {"/@note", "/@empty", "/config", "/blank", "/x@fnv1a64", "/config@fnv1a64"}) {
      EXPECT_FALSE(IsVariableString(path, object)) << path << " " << object;
    }
    const File in = File::Open(path);
    EXPECT_EQ(in.GetStringAttribute("note"), "ünïcode");
    EXPECT_EQ(in.GetStringAttribute("empty"), "");
    EXPECT_EQ(in.GetStringAttribute("spaces"), " a  ");
    EXPECT_EQ(in.ReadString("config"), "a: 1\n");
    EXPECT_EQ(in.ReadString("blank"), "");
    EXPECT_EQ(in.Read<float>("x").data, std::vector<float>{1.0f});
  }
}

TEST_F(H5Test, FixedLengthStringsOfOtherWritersRead) {
  for (const H5T_str_t pad : {H5T_STR_NULLTERM, H5T_STR_NULLPAD, H5T_STR_SPACEPAD}) {
    const std::string path = Path("fixed" + std::to_string(static_cast<int>(pad)) + ".h5");
    WriteForeignFile(path, false, pad, "name: lift_cube");
    const File f = File::Open(path);
    EXPECT_EQ(f.GetStringAttribute("note"), "name: lift_cube") << pad;
    EXPECT_EQ(f.ReadString("config"), "name: lift_cube") << pad;
    EXPECT_EQ(f.Read<float>("x").data, (std::vector<float>{1.0f, 2.0f})) << pad;
  }
}

TEST_F(H5Test, VariableLengthStringsOfAFileWithoutDigestAreRefusedBeforeHdf5ReadsThem) {
  // HDF5 1.10 reads variable-length strings from the global heap, whose readers crash or hang on damaged
  // files (fuzz/hdf5_findings/README.md): without the whole-file digest nothing vouches for the heap.
  const std::string path = Path("h5py.h5");
  WriteForeignFile(path, true, H5T_STR_NULLTERM, "name: lift_cube");
  const File f = File::Open(path);
  const std::string attribute = ErrorOf([&] { f.GetStringAttribute("note"); });
  EXPECT_THAT(attribute,
              StartsWith(path + ": /@note: attribute is a variable-length string and the file has no "
                                "difftop digest; HDF5 1.10 cannot read such strings safely"));
  EXPECT_THAT(attribute, HasSubstr("Re-save it with difftop"));
  EXPECT_THAT(attribute, HasSubstr("write fixed-length strings (h5py: np.bytes_ / dtype 'S')"));
  EXPECT_THAT(
      ErrorOf([&] { f.ReadString("config"); }),
      HasSubstr(path +
                ": /config: text dataset is a variable-length string and the file has no difftop digest"));
  EXPECT_THAT(ErrorOf([&] { f.Read<float>("x"); }),
              HasSubstr(path + ": /x@fnv1a64: attribute is a variable-length string"));
  // What does not touch the strings still works: the type and shape, the names.
  EXPECT_EQ(f.Info("x").shape, (Shape{2}));
  EXPECT_THAT(f.ListAttributes(), ElementsAre("note"));
}

TEST_F(H5Test, VariableLengthStringsOfAVerifiedFileRead) {
  // A file with a whole-file digest that matches (difftop's files before fixed-length strings): the
  // digest vouches for every byte, so its variable-length strings are read, also once opened for writing.
  const std::string foreign = Path("foreign.h5"), path = Path("verified.h5");
  WriteForeignFile(foreign, true, H5T_STR_NULLTERM, "name: lift_cube");
  const std::string image = ReadFile(foreign);
  std::string block = "DIFFTOP-FILE-DIGEST fnv1a64 " + Hex64(Fnv1a64(image)) + " bytes " +
                      std::to_string(image.size()) + "\n";
  block.resize(512, '\0');
  WriteBytes(path, block + image);
  for (const File::Mode mode : {File::Mode::kReadOnly, File::Mode::kReadWrite}) {
    const File f = File::Open(path, mode);
    EXPECT_EQ(f.GetStringAttribute("note"), "name: lift_cube");
    EXPECT_EQ(f.ReadString("config"), "name: lift_cube");
    EXPECT_EQ(f.Read<float>("x").data, (std::vector<float>{1.0f, 2.0f}));
  }
  // Opening it for writing blanked the line: from now on it is an unverified file.
  EXPECT_THAT(ErrorOf([&] { File::Open(path).GetStringAttribute("note"); }),
              HasSubstr("/@note: attribute is a variable-length string and the file has no difftop digest"));
}

TEST_F(H5Test, StringAttributesHoldAtMostTheLimit) {
  const std::string path = Path("long.h5");
  const std::string longest(kMaxStringAttributeBytes, 'a');
  {
    const File f = File::Create(path);
    f.SetStringAttribute("longest", longest);
    EXPECT_THAT(
        ErrorOf([&] { f.SetStringAttribute("more", longest + "b"); }),
        HasSubstr(path + ": /@more: cannot write the attribute: its value is 60001 bytes, more than the "
                         "60000 a string attribute holds"));
  }
  EXPECT_EQ(File::Open(path).GetStringAttribute("longest"), longest);
}

TEST_F(H5Test, MissingFileIsADataError) {
  const std::string path = Path("nope.h5");
  const std::string e = ErrorOf([&] { File::Open(path); });
  EXPECT_THAT(e, StartsWith(path + ": /: no such file"));
}

TEST_F(H5Test, ForeignFileIsADataError) {
  const std::string path = Path("notes.txt");
  std::ofstream(path) << "this is a text file, not HDF5\n";
  EXPECT_THAT(ErrorOf([&] { File::Open(path); }), StartsWith(path + ": /: not an HDF5 file"));
  const std::string empty = Path("empty.h5");
  std::ofstream(empty).close();
  EXPECT_THAT(ErrorOf([&] { File::Open(empty); }), HasSubstr("the file is empty (0 bytes)"));
}

TEST_F(H5Test, TruncatedFileIsADataError) {
  const std::string path = Path("trunc.h5");
  {
    File f = File::Create(path);
    f.Write<float>("x", std::vector<float>(4096, 1.0f), {64, 64});
  }
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
  const std::string e = ErrorOf([&] { File::Open(path).Read<float>("x"); });
  EXPECT_THAT(e, StartsWith(path + ": /: the file is truncated"));
  EXPECT_THAT(e, HasSubstr("write or copy it again"));
}

TEST_F(H5Test, MissingObjectsNameThePathAndTheSiblings) {
  const std::string path = Path("m.h5");
  {
    File f = File::Create(path);
    f.Write<float>("data/demo_0/actions", std::vector<float>{1, 2}, {2});
    f.CreateGroup("data/demo_1");
  }
  const File f = File::Open(path);
  EXPECT_THAT(ErrorOf([&] { f.Read<float>("data/demo_0/obs"); }),
              HasSubstr(path + ": /data/demo_0/obs: no such dataset; /data/demo_0 it has: actions"));
  EXPECT_THAT(
      ErrorOf([&] { f.OpenGroup("data/demo_3/obs"); }),
      HasSubstr("/data/demo_3/obs: no such group ('demo_3' is missing in /data); /data it has: demo_0, "
                "demo_1"));
  EXPECT_THAT(ErrorOf([&] { f.OpenGroup("data/demo_0/actions"); }),
              HasSubstr("/data/demo_0/actions: is a dataset, expected a group"));
  EXPECT_THAT(ErrorOf([&] { f.Read<float>("data/demo_0/actions/x"); }),
              HasSubstr("/data/demo_0/actions is a dataset, not a group"));
  EXPECT_THAT(ErrorOf([&] { f.Read<float>("data/demo_1"); }),
              HasSubstr("/data/demo_1: is a group, expected a dataset"));
}

TEST_F(H5Test, WrongTypeAndShapeAreDataErrors) {
  const std::string path = Path("t.h5");
  {
    File f = File::Create(path);
    f.Write<double>("obs", std::vector<double>(6, 0.0), {2, 3});
  }
  const File f = File::Open(path);
  EXPECT_THAT(
      ErrorOf([&] { f.Read<float>("obs"); }),
      HasSubstr("/obs: dataset has element type float64, expected float32 (write it with that type, e.g. "
                "numpy a.astype(np.float32))"));
  EXPECT_THAT(ErrorOf([&] {
                f.Read<double>("obs", {-1, 4});
              }),
              HasSubstr("/obs: dataset has shape (2, 3), expected (-1, 4) (-1 = any extent)"));
  EXPECT_THAT(ErrorOf([&] { f.Read<double>("obs", {6}); }),
              HasSubstr("dataset has shape (2, 3), expected (6,)"));
  EXPECT_NO_THROW(f.Read<double>("obs", {-1, 3}));
}

TEST_F(H5Test, WriteErrorsAreDataErrors) {
  const std::string path = Path("w.h5");
  File f = File::Create(path);
  f.Write<float>("x", std::vector<float>{1}, {1});
  EXPECT_THAT(ErrorOf([&] { f.Write<float>("x", std::vector<float>{1}, {1}); }),
              HasSubstr("/x: cannot write the dataset: the name already exists"));
  EXPECT_THAT(ErrorOf([&] {
                f.Write<float>("y", std::vector<float>{1, 2}, {3});
              }),
              HasSubstr("/y: cannot write 2 values as shape (3,) (3 values)"));
  EXPECT_THAT(ErrorOf([&] { f.Write<float>("x/z", std::vector<float>{1}, {1}); }),
              HasSubstr("/x/z: cannot create it: /x is a dataset, not a group"));
  EXPECT_THAT(ErrorOf([&] {
                f.Write<float>("c", std::vector<float>(4), {2, 2}, WriteOptions::Chunked({3, 2}));
              }),
              HasSubstr("chunk (3, 2) must lie within 1 and the shape (2, 2)"));
  EXPECT_THAT(ErrorOf([&] {
                f.Write<float>("c", std::vector<float>(4), {2, 2}, WriteOptions::Gzip(12));
              }),
              HasSubstr("gzip_level must be in [0, 9], got 12"));
  EXPECT_THAT(ErrorOf([&] { f.CreateGroup("x"); }),
              HasSubstr("/x: cannot create the group: it already exists"));
  EXPECT_THAT(ErrorOf([&] { File::Create(Path("no/such/dir/f.h5")); }), HasSubstr("does not exist"));
}

TEST_F(H5Test, ReadOnlyFileRefusesWrites) {
  const std::string path = Path("ro.h5");
  File::Create(path).Write<float>("x", std::vector<float>{1}, {1});
  {
    const File f = File::Open(path);
    const std::string e = ErrorOf([&] { f.Write<float>("y", std::vector<float>{1}, {1}); });
    EXPECT_THAT(e, StartsWith(path + ": /y: cannot write the dataset"));
  }
  File rw = File::Open(path, File::Mode::kReadWrite);
  rw.Write<float>("y", std::vector<float>{2}, {1});
  EXPECT_THAT(rw.Read<float>("y").data, ElementsAre(2.0f));
}

}  // namespace
}  // namespace difftop::h5
