#include "model/checkpoint/unpickler.h"

#include <cstring>
#include <limits>
#include <optional>
#include <unordered_map>
#include <utility>

#include "model/checkpoint/byte_reader.h"
#include "model/checkpoint/checkpoint_error.h"

namespace depth::model {
namespace {

using Kind = PickleObject::Kind;

// Pickle opcodes, named as in CPython's pickletools.
enum Opcode : std::uint8_t {
  kProto = 0x80,
  kFrame = 0x95,
  kStop = '.',
  kMark = '(',
  kEmptyDict = '}',
  kEmptyList = ']',
  kEmptyTuple = ')',
  kTuple = 't',
  kTuple1 = 0x85,
  kTuple2 = 0x86,
  kTuple3 = 0x87,
  kSetItem = 's',
  kSetItems = 'u',
  kAppend = 'a',
  kAppends = 'e',
  kBinUnicode = 'X',
  kShortBinUnicode = 0x8c,
  kBinUnicode8 = 0x8d,
  kBinInt = 'J',
  kBinInt1 = 'K',
  kBinInt2 = 'M',
  kLong1 = 0x8a,
  kBinFloat = 'G',
  kNewTrue = 0x88,
  kNewFalse = 0x89,
  kNone = 'N',
  kBinPut = 'q',
  kLongBinPut = 'r',
  kMemoize = 0x94,
  kBinGet = 'h',
  kLongBinGet = 'j',
  kGlobal = 'c',
  kStackGlobal = 0x93,
  kReduce = 'R',
  kBuild = 'b',
  kBinPersId = 'Q',
};

constexpr int kHighestProtocol = 5;
constexpr char kOrderedDict[] = "collections.OrderedDict";
constexpr char kRebuildTensor[] = "torch._utils._rebuild_tensor_v2";
constexpr char kRebuildParameter[] = "torch._utils._rebuild_parameter";

const char* KindName(Kind kind) {
  switch (kind) {
    case Kind::kNone: return "None";
    case Kind::kBool: return "bool";
    case Kind::kInt: return "int";
    case Kind::kFloat: return "float";
    case Kind::kString: return "str";
    case Kind::kTuple: return "tuple";
    case Kind::kList: return "list";
    case Kind::kDict: return "dict";
    case Kind::kGlobal: return "global";
    case Kind::kStorage: return "storage";
    case Kind::kTensor: return "tensor";
  }
  return "?";
}

// The dtype of a torch.*Storage global, or nullopt for any other name.
std::optional<torch::ScalarType> StorageDtype(const std::string& global) {
  static const std::pair<const char*, torch::ScalarType> kStorages[] = {
      {"torch.DoubleStorage", torch::kDouble}, {"torch.FloatStorage", torch::kFloat},
      {"torch.HalfStorage", torch::kHalf},     {"torch.BFloat16Storage", torch::kBFloat16},
      {"torch.LongStorage", torch::kLong},     {"torch.IntStorage", torch::kInt},
      {"torch.ShortStorage", torch::kShort},   {"torch.CharStorage", torch::kChar},
      {"torch.ByteStorage", torch::kByte},     {"torch.BoolStorage", torch::kBool},
  };
  for (const auto& [name, dtype] : kStorages) {
    if (global == name) return dtype;
  }
  return std::nullopt;
}

class Machine {
 public:
  Machine(std::string_view bytes, const StorageLoader& load_storage)
      : reader_(bytes), load_storage_(load_storage) {}

  Unpickled Run() {
    while (true) {
      if (reader_.AtEnd()) throw CheckpointError("pickle ends without STOP");
      const std::size_t position = reader_.position();
      const std::uint8_t opcode = reader_.U8();
      try {
        if (opcode == kStop) break;
        Step(opcode);
      } catch (const CheckpointError& error) {
        throw CheckpointError("pickle opcode 0x" + Hex(opcode) + " at byte " +
                              std::to_string(position) + ": " + error.what());
      }
    }
    if (!marks_.empty()) throw CheckpointError("pickle stops with an unclosed MARK");
    if (stack_.size() != 1) {
      throw CheckpointError("pickle stops with " + std::to_string(stack_.size()) +
                            " objects on its stack instead of one");
    }
    result_.root = stack_.back();
    return std::move(result_);
  }

 private:
  static std::string Hex(std::uint8_t byte) {
    constexpr char kDigits[] = "0123456789abcdef";
    return {kDigits[byte >> 4], kDigits[byte & 0xF]};
  }

  void Step(std::uint8_t opcode) {
    switch (opcode) {
      case kProto: {
        const int protocol = reader_.U8();
        if (protocol > kHighestProtocol) {
          throw CheckpointError("unsupported pickle protocol " + std::to_string(protocol));
        }
        break;
      }
      case kFrame: reader_.U64(); break;  // framing only hints at buffering
      case kMark: marks_.push_back(stack_.size()); break;
      case kEmptyDict: Push(Object(Kind::kDict)); break;
      case kEmptyList: Push(Object(Kind::kList)); break;
      case kEmptyTuple: Push(Object(Kind::kTuple)); break;
      case kTuple: PushTuple(PopToMark()); break;
      case kTuple1: PushTuple(PopItems(1)); break;
      case kTuple2: PushTuple(PopItems(2)); break;
      case kTuple3: PushTuple(PopItems(3)); break;
      case kSetItem: AddToTop(Kind::kDict, PopItems(2)); break;
      case kSetItems: {
        std::vector<PickleId> items = PopToMark();
        if (items.size() % 2 != 0) throw CheckpointError("SETITEMS with an odd item count");
        AddToTop(Kind::kDict, items);
        break;
      }
      case kAppend: AddToTop(Kind::kList, PopItems(1)); break;
      case kAppends: AddToTop(Kind::kList, PopToMark()); break;
      case kBinUnicode: PushString(reader_.U32()); break;
      case kShortBinUnicode: PushString(reader_.U8()); break;
      case kBinUnicode8: PushString(reader_.U64()); break;
      case kBinInt: PushInt(static_cast<std::int32_t>(reader_.U32())); break;
      case kBinInt1: PushInt(reader_.U8()); break;
      case kBinInt2: PushInt(reader_.U16()); break;
      case kLong1: PushInt(ReadLong1()); break;
      case kBinFloat: {
        const std::uint64_t bits = reader_.BigEndian(8);
        PickleObject object = Object(Kind::kFloat);
        std::memcpy(&object.real, &bits, sizeof bits);
        Push(std::move(object));
        break;
      }
      case kNewTrue: PushBool(true); break;
      case kNewFalse: PushBool(false); break;
      case kNone: Push(Object(Kind::kNone)); break;
      case kBinPut: Memoize(reader_.U8()); break;
      case kLongBinPut: Memoize(reader_.U32()); break;
      case kMemoize: Memoize(static_cast<std::uint32_t>(memo_.size())); break;
      case kBinGet: Recall(reader_.U8()); break;
      case kLongBinGet: Recall(reader_.U32()); break;
      case kGlobal: {
        const std::string module(reader_.Line());
        PushGlobal(module, std::string(reader_.Line()));
        break;
      }
      case kStackGlobal: {
        const std::vector<PickleId> names = PopItems(2);
        PushGlobal(String(names[0]), String(names[1]));
        break;
      }
      case kReduce: {
        const std::vector<PickleId> call = PopItems(2);
        stack_.push_back(Reduce(call[0], call[1]));
        break;
      }
      case kBuild: Build(PopItems(1)[0]); break;
      case kBinPersId: Push(LoadStorage(PopItems(1)[0])); break;
      default: throw CheckpointError("unsupported pickle opcode (torch.save never emits it)");
    }
  }

  static PickleObject Object(Kind kind) {
    PickleObject object;
    object.kind = kind;
    return object;
  }

  const PickleObject& At(PickleId id) const { return result_.objects[id]; }

  // Invalidates references into result_.objects.
  PickleId Add(PickleObject object) {
    if (result_.objects.size() >= std::numeric_limits<PickleId>::max()) {
      throw CheckpointError("too many pickle objects");
    }
    result_.objects.push_back(std::move(object));
    return static_cast<PickleId>(result_.objects.size() - 1);
  }

  void Push(PickleObject object) { stack_.push_back(Add(std::move(object))); }

  void PushInt(std::int64_t value) {
    PickleObject object = Object(Kind::kInt);
    object.integer = value;
    Push(std::move(object));
  }

  void PushBool(bool value) {
    PickleObject object = Object(Kind::kBool);
    object.integer = value ? 1 : 0;
    Push(std::move(object));
  }

  void PushString(std::uint64_t size) {
    PickleObject object = Object(Kind::kString);
    object.text = std::string(reader_.Bytes(size));
    Push(std::move(object));
  }

  void PushTuple(std::vector<PickleId> items) {
    PickleObject object = Object(Kind::kTuple);
    object.items = std::move(items);
    Push(std::move(object));
  }

  // LONG1: a little-endian two's-complement integer; only int64 range is
  // meaningful in a state dict.
  std::int64_t ReadLong1() {
    const std::size_t size = reader_.U8();
    if (size > 8) throw CheckpointError("integer wider than 64 bits");
    std::uint64_t value = reader_.LittleEndian(size);
    if (size > 0 && size < 8 && (value >> (8 * size - 1)) != 0) {
      value |= ~std::uint64_t{0} << (8 * size);
    }
    return static_cast<std::int64_t>(value);
  }

  // Objects below the innermost MARK are out of reach until it is popped.
  std::size_t Reachable() const { return stack_.size() - (marks_.empty() ? 0 : marks_.back()); }

  PickleId Top() const {
    if (Reachable() == 0) throw CheckpointError("pickle stack underflow");
    return stack_.back();
  }

  std::vector<PickleId> PopItems(std::size_t count) {
    if (Reachable() < count) throw CheckpointError("pickle stack underflow");
    std::vector<PickleId> items(stack_.end() - count, stack_.end());
    stack_.resize(stack_.size() - count);
    return items;
  }

  std::vector<PickleId> PopToMark() {
    if (marks_.empty()) throw CheckpointError("no MARK to pop to");
    const std::size_t mark = marks_.back();
    marks_.pop_back();
    std::vector<PickleId> items(stack_.begin() + mark, stack_.end());
    stack_.resize(mark);
    return items;
  }

  // Appends items to the list or dict on top of the stack.
  void AddToTop(Kind kind, const std::vector<PickleId>& items) {
    PickleObject& target = result_.objects[Top()];
    if (target.kind != kind) {
      throw CheckpointError(std::string("cannot add items to a ") + KindName(target.kind));
    }
    target.items.insert(target.items.end(), items.begin(), items.end());
  }

  void Memoize(std::uint32_t key) { memo_[key] = Top(); }

  void Recall(std::uint32_t key) {
    const auto found = memo_.find(key);
    if (found == memo_.end()) {
      throw CheckpointError("memo key " + std::to_string(key) + " was never stored");
    }
    stack_.push_back(found->second);
  }

  const std::string& String(PickleId id) const {
    if (At(id).kind != Kind::kString) {
      throw CheckpointError(std::string("expected a str, found a ") + KindName(At(id).kind));
    }
    return At(id).text;
  }

  void PushGlobal(const std::string& module, const std::string& name) {
    PickleObject object = Object(Kind::kGlobal);
    object.text = module + "." + name;
    if (object.text != kOrderedDict && object.text != kRebuildTensor &&
        object.text != kRebuildParameter && !StorageDtype(object.text)) {
      throw CheckpointError("pickle references global '" + object.text +
                            "', which this reader does not allow (it only "
                            "reads state dicts of tensors)");
    }
    Push(std::move(object));
  }

  const PickleObject& Expect(PickleId id, Kind kind, const char* what) const {
    if (At(id).kind != kind) {
      throw CheckpointError(std::string(what) + " must be a " + KindName(kind) + ", found a " +
                            KindName(At(id).kind));
    }
    return At(id);
  }

  PickleId Reduce(PickleId callable, PickleId arguments) {
    const std::string function = Expect(callable, Kind::kGlobal, "REDUCE callable").text;
    const std::vector<PickleId> args = Expect(arguments, Kind::kTuple, "REDUCE arguments").items;
    if (function == kOrderedDict) {
      if (!args.empty()) throw CheckpointError("OrderedDict() takes no arguments here");
      return Add(Object(Kind::kDict));
    }
    if (function == kRebuildTensor) return Add(RebuildTensor(args));
    if (function == kRebuildParameter) {
      // (data, requires_grad, backward_hooks): the parameter is its data.
      if (args.size() != 3) throw CheckpointError("_rebuild_parameter takes 3 arguments");
      Expect(args[0], Kind::kTensor, "parameter data");
      return args[0];
    }
    throw CheckpointError("'" + function + "' cannot be called");
  }

  std::int64_t Int(PickleId id, const char* what) const {
    return Expect(id, Kind::kInt, what).integer;
  }

  std::vector<std::int64_t> IntTuple(PickleId id, const char* what) const {
    std::vector<std::int64_t> values;
    for (const PickleId item : Expect(id, Kind::kTuple, what).items) {
      values.push_back(Int(item, what));
    }
    return values;
  }

  // _rebuild_tensor_v2(storage, offset, size, stride, requires_grad,
  // backward_hooks[, metadata]): a strided view that must lie inside storage.
  PickleObject RebuildTensor(const std::vector<PickleId>& args) const {
    if (args.size() != 6 && args.size() != 7) {
      throw CheckpointError("_rebuild_tensor_v2 takes 6 or 7 arguments, got " +
                            std::to_string(args.size()));
    }
    const torch::Tensor& storage = Expect(args[0], Kind::kStorage, "tensor storage").tensor;
    const std::int64_t offset = Int(args[1], "storage offset");
    const std::vector<std::int64_t> size = IntTuple(args[2], "tensor size");
    const std::vector<std::int64_t> stride = IntTuple(args[3], "tensor stride");
    Expect(args[4], Kind::kBool, "requires_grad");
    CheckView(storage.numel(), offset, size, stride);
    PickleObject tensor = Object(Kind::kTensor);
    tensor.tensor = storage.as_strided(size, stride, offset);
    return tensor;
  }

  static void CheckView(std::int64_t storage_numel, std::int64_t offset,
                        const std::vector<std::int64_t>& size,
                        const std::vector<std::int64_t>& stride) {
    const auto fail = [&](const std::string& problem) {
      throw CheckpointError("tensor view (offset " + std::to_string(offset) + ", size " +
                            c10::str(size) + ", stride " + c10::str(stride) + ") " + problem);
    };
    if (size.size() != stride.size()) fail("has sizes and strides of different lengths");
    if (offset < 0) fail("has a negative offset");
    const std::string past_end =
        "reaches past its storage of " + std::to_string(storage_numel) + " elements";
    bool empty = false;
    std::int64_t last = offset;  // storage index of the view's last element
    for (std::size_t d = 0; d < size.size(); ++d) {
      if (size[d] < 0 || stride[d] < 0) fail("has a negative size or stride");
      std::int64_t span = 0;
      if (size[d] == 0) {
        empty = true;
      } else if (__builtin_mul_overflow(size[d] - 1, stride[d], &span) ||
                 __builtin_add_overflow(last, span, &last)) {
        fail(past_end);
      }
    }
    if (empty ? offset > storage_numel : last >= storage_numel) fail(past_end);
  }

  // BUILD sets attributes; the only ones torch.save writes are an
  // OrderedDict's _metadata, which a state dict reader does not need.
  void Build(PickleId state) {
    const Kind target = At(Top()).kind;
    if (target != Kind::kDict || At(state).kind != Kind::kDict) {
      throw CheckpointError(std::string("BUILD of a ") + KindName(target) + " with a " +
                            KindName(At(state).kind) + " state is not supported");
    }
  }

  // torch's persistent id: ('storage', storage type, key, location, numel).
  PickleObject LoadStorage(PickleId id) const {
    const std::vector<PickleId>& pid = Expect(id, Kind::kTuple, "persistent id").items;
    if (pid.size() != 5 || String(pid[0]) != "storage") {
      throw CheckpointError("persistent id is not ('storage', type, key, location, numel)");
    }
    const std::string& type = Expect(pid[1], Kind::kGlobal, "storage type").text;
    const std::optional<torch::ScalarType> dtype = StorageDtype(type);
    if (!dtype) throw CheckpointError("'" + type + "' is not a storage type");
    const std::string& key = String(pid[2]);
    String(pid[3]);  // the device it was saved from: storages load onto the CPU
    const std::int64_t numel = Int(pid[4], "storage size");
    if (numel < 0) throw CheckpointError("negative storage size");
    PickleObject storage = Object(Kind::kStorage);
    storage.tensor = load_storage_(key, *dtype, numel);
    return storage;
  }

  ByteReader reader_;
  const StorageLoader& load_storage_;
  Unpickled result_;
  std::vector<PickleId> stack_;
  std::vector<std::size_t> marks_;  // stack sizes at each open MARK
  std::unordered_map<std::uint32_t, PickleId> memo_;
};

}  // namespace

Unpickled Unpickle(std::string_view bytes, const StorageLoader& load_storage) {
  return Machine(bytes, load_storage).Run();
}

}  // namespace depth::model
