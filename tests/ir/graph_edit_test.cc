// Use-def edits on a hand-made layer graph: x -> a -> b, a -> c, (b, c) -> cat.
#include <gtest/gtest.h>

#include "ir/graph_edit.h"

namespace taxel {
namespace {

ir::Model Diamond() {
  ir::Model model;
  model.inputs = {ir::Input{}};
  model.inputs[0].name = "x";
  model.layers = {ir::Layer{"a", {"x"}, ir::Relu{}}, ir::Layer{"b", {"a"}, ir::Relu{}},
                  ir::Layer{"c", {"a"}, ir::Sigmoid{}}, ir::Layer{"cat", {"b", "c", "b"}, ir::Concat{}}};
  model.output = "cat";
  return model;
}

TEST(GraphEdit, FindsProducersAndReaders) {
  ir::Model model = Diamond();
  ASSERT_NE(ir::FindLayer(model, "c"), nullptr);
  EXPECT_EQ(ir::FindLayer(model, "c")->name, "c");
  EXPECT_EQ(ir::FindLayer(model, "x"), nullptr) << "a model input is not a layer";
  EXPECT_EQ(ir::Consumers(model, "a"), (std::vector<size_t>{1, 2}));
  EXPECT_EQ(ir::Consumers(model, "b"), (std::vector<size_t>{3})) << "a layer reading b twice is one reader";
  EXPECT_TRUE(ir::Consumers(model, "cat").empty());
}

TEST(GraphEdit, SingleReaderExcludesFanOutAndTheOutput) {
  ir::Model model = Diamond();
  EXPECT_FALSE(ir::HasSingleReader(model, "a")) << "read by b and c";
  EXPECT_TRUE(ir::HasSingleReader(model, "c"));
  EXPECT_FALSE(ir::HasSingleReader(model, "cat")) << "the output is read by the caller";
  model.output = "c";
  EXPECT_FALSE(ir::HasSingleReader(model, "c")) << "an output read by a layer too";
}

TEST(GraphEdit, ReplaceAllUsesMovesEveryReadAndTheOutput) {
  ir::Model model = Diamond();
  ir::ReplaceAllUses(model, "b", "c");
  EXPECT_EQ(model.layers[3].inputs, (std::vector<std::string>{"c", "c", "c"})) << "every position, not only the first";
  ir::ReplaceAllUses(model, "cat", "a");
  EXPECT_EQ(model.output, "a");
  EXPECT_EQ(model.layers[1].inputs, (std::vector<std::string>{"a"})) << "other reads untouched";
}

}  // namespace
}  // namespace taxel
