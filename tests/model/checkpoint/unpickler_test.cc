#include "model/checkpoint/unpickler.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "model/checkpoint/checkpoint_error.h"
#include "model/checkpoint/pickle_writer.h"

namespace depth::model {
namespace {

using ::testing::HasSubstr;
using namespace std::string_literals;
using Kind = PickleObject::Kind;

// Storage "<key>" is arange(numel) of the requested dtype.
torch::Tensor ArangeStorage(const std::string&, torch::ScalarType dtype, std::int64_t numel) {
  return torch::arange(numel).to(dtype);
}

Unpickled UnpickleBody(const std::string& body) {
  return Unpickle(pickle::Program(body), ArangeStorage);
}

void ExpectRejected(const std::string& bytes, const std::string& message) {
  try {
    Unpickle(bytes, ArangeStorage);
    ADD_FAILURE() << "accepted; expected an error containing: " << message;
  } catch (const CheckpointError& error) {
    EXPECT_THAT(error.what(), HasSubstr(message));
  }
}

TEST(UnpicklerTest, BuildsPlainData) {
  // {'a': [1, -2, 300, 70000, 2**40], 'b': (True, False, None, 0.5),
  //  'c': 'x', 'd': <the list of 'a', through the memo>}
  const Unpickled result =
      UnpickleBody("}q\x00("s + pickle::Str("a") + "]q\x01(K\x01J\xfe\xff\xff\xffM\x2c\x01" +
                   pickle::Int(70000) + "\x8a\x06\x00\x00\x00\x00\x00\x01"s + "e" +
                   pickle::Str("b") + "(\x88\x89NG\x3f\xe0\x00\x00\x00\x00\x00\x00t"s +
                   pickle::Str("c") + "\x8c\x01x" + pickle::Str("d") + "h\x01" + "u");
  const PickleObject& root = result[result.root];
  ASSERT_EQ(root.kind, Kind::kDict);
  ASSERT_EQ(root.items.size(), 8u);
  EXPECT_EQ(result[root.items[0]].text, "a");
  const PickleObject& list = result[root.items[1]];
  ASSERT_EQ(list.kind, Kind::kList);
  std::vector<std::int64_t> ints;
  for (const PickleId id : list.items) ints.push_back(result[id].integer);
  EXPECT_EQ(ints, (std::vector<std::int64_t>{1, -2, 300, 70000, std::int64_t{1} << 40}));
  const PickleObject& tuple = result[root.items[3]];
  ASSERT_EQ(tuple.kind, Kind::kTuple);
  ASSERT_EQ(tuple.items.size(), 4u);
  EXPECT_EQ(result[tuple.items[0]].kind, Kind::kBool);
  EXPECT_EQ(result[tuple.items[0]].integer, 1);
  EXPECT_EQ(result[tuple.items[1]].integer, 0);
  EXPECT_EQ(result[tuple.items[2]].kind, Kind::kNone);
  EXPECT_EQ(result[tuple.items[3]].real, 0.5);
  EXPECT_EQ(result[root.items[5]].text, "x");
  EXPECT_EQ(root.items[7], root.items[1]);  // BINGET shares the object
}

TEST(UnpicklerTest, RebuildsTensorViewsOfStorages) {
  pickle::TensorSpec spec;
  spec.storage_numel = 12;
  spec.offset = 1;
  spec.size = {2, 3};
  spec.stride = {5, 2};
  const Unpickled result = UnpickleBody(pickle::Tensor(spec));
  const PickleObject& tensor = result[result.root];
  ASSERT_EQ(tensor.kind, Kind::kTensor);
  EXPECT_TRUE(tensor.tensor.equal(torch::tensor({{1, 3, 5}, {6, 8, 10}}).to(torch::kFloat)));

  // _rebuild_parameter(tensor, True, OrderedDict()) is the tensor.
  const Unpickled parameter =
      UnpickleBody(pickle::Global("torch._utils", "_rebuild_parameter") + "(" + pickle::Tensor({}) +
                   "\x88" + pickle::Global("collections", "OrderedDict") + ")Rt" + "R");
  EXPECT_TRUE(parameter[parameter.root].tensor.equal(torch::arange(4).to(torch::kFloat)));
}

TEST(UnpicklerTest, RejectsViewsOutsideTheirStorage) {
  const auto expect_view_rejected = [](pickle::TensorSpec spec, const std::string& message) {
    ExpectRejected(pickle::Program(pickle::Tensor(spec)), message);
  };
  pickle::TensorSpec spec;
  spec.storage_numel = 4;
  spec.offset = 1;
  expect_view_rejected(spec, "reaches past its storage of 4 elements");
  spec.offset = 0;
  spec.size = {2, 2};
  spec.stride = {3, 1};
  expect_view_rejected(spec, "reaches past its storage");
  spec.stride = {1};
  expect_view_rejected(spec, "different lengths");
  spec.size = {4};
  spec.stride = {-1};
  expect_view_rejected(spec, "negative size or stride");
  spec.size = {2, 2};
  spec.stride = {std::int64_t{1} << 62, std::int64_t{1} << 62};
  expect_view_rejected(spec, "reaches past its storage");
  spec.offset = -1;
  spec.size = {0};
  spec.stride = {1};
  expect_view_rejected(spec, "negative offset");
  spec.offset = 5;
  expect_view_rejected(spec, "reaches past its storage");
}

TEST(UnpicklerTest, AcceptsEmptyViewsAtTheStorageEnd) {
  pickle::TensorSpec spec;
  spec.offset = 4;
  spec.size = {0, 3};
  spec.stride = {3, 1};
  const Unpickled result = UnpickleBody(pickle::Tensor(spec));
  EXPECT_EQ(result[result.root].tensor.sizes(), (std::vector<std::int64_t>{0, 3}));
}

TEST(UnpicklerTest, RejectsUnknownGlobals) {
  // The classic exploit: os.system('...') through GLOBAL + REDUCE.
  ExpectRejected(
      pickle::Program(pickle::Global("os", "system") + "(" + pickle::Str("touch /tmp/x") + "tR"),
      "global 'os.system', which this reader does not allow");
  ExpectRejected(pickle::Program(pickle::Str("builtins") + pickle::Str("eval") + "\x93"),
                 "global 'builtins.eval'");
  ExpectRejected(pickle::Program(pickle::Global("torch", "FloatStorage") + ")R"),
                 "'torch.FloatStorage' cannot be called");
}

TEST(UnpicklerTest, RejectsMalformedPrograms) {
  ExpectRejected("", "pickle ends without STOP");
  ExpectRejected("\x80\x02}", "pickle ends without STOP");
  ExpectRejected("\x80\x09}.", "unsupported pickle protocol 9");
  ExpectRejected(pickle::Program("}(" + pickle::Str("k") + "s"), "stack underflow");
  ExpectRejected(pickle::Program("s"), "stack underflow");
  ExpectRejected(pickle::Program("u"), "no MARK");
  ExpectRejected(pickle::Program("}(K\x01u"), "odd item count");
  ExpectRejected(pickle::Program("]}K\x01s"), "cannot add items to a list");
  ExpectRejected(pickle::Program(")K\x01"
                                 "a"),
                 "cannot add items to a tuple");
  ExpectRejected(pickle::Program("h\x07"), "memo key 7 was never stored");
  ExpectRejected(pickle::Program("X\xff\xff\xff\x7f"), "truncated data");
  ExpectRejected(pickle::Program("\x8a\x09" + std::string(9, '\0')), "wider than 64 bits");
  ExpectRejected(pickle::Program("]}b"), "BUILD of a list");
  ExpectRejected(pickle::Program("cos\nsystem"), "unterminated line");
  ExpectRejected(pickle::Program("I1\n"), "opcode 0x49 at byte 2: unsupported pickle opcode");
  ExpectRejected(pickle::Program("}}"), "2 objects on its stack");
  ExpectRejected(pickle::Program("(N"), "unclosed MARK");
  ExpectRejected(pickle::Program("NQ"), "persistent id must be a tuple");
  ExpectRejected(
      pickle::Program("(" + pickle::Str("storage") + pickle::Global("collections", "OrderedDict") +
                      pickle::Str("0") + pickle::Str("cpu") + "K\x01tQ"),
      "'collections.OrderedDict' is not a storage type");
}

TEST(UnpicklerTest, SurvivesSelfReferences) {
  // l = []; l.append(l): ids make the cycle harmless.
  const Unpickled result = UnpickleBody(
      "]q\x00h\x00"
      "a"s);
  EXPECT_EQ(result[result.root].items, std::vector<PickleId>{result.root});
}

}  // namespace
}  // namespace depth::model
