// The wire contract grows backwards compatibly (the improvement probabilities, the lists'
// pages): a client built from the contract before them (no Decision fields 15 and 16,
// no SessionOptions fields 6 to 8, no MODE_MAX_PROBABILITY, no page_size, page_token
// or next_page_token, ...) reads the new answers field for field and keeps the new
// fields as unknown ones, and its requests mean what they meant.
#include <algorithm>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/descriptor.pb.h"
#include "google/protobuf/dynamic_message.h"
#include "gtest/gtest.h"
#include "opportune/v1/opportune.pb.h"

namespace opportune::server {
namespace {

using google::protobuf::DescriptorPool;
using google::protobuf::FileDescriptorProto;

// The fields each message had before the probabilities and the pages, by name and
// number: a field renumbered or renamed since fails here.
const std::map<std::string, std::string>& OldFields() {
  static const auto* fields = new std::map<std::string, std::string>{
      {"Decision",
       "state=1 automaton_state=2 rule=3 action=4 actions=5 aim=6 improvement_targets=7 "
       "secured=8 node=9 improved=10 replanned=11 guaranteed=12 possible=13 "
       "explanation=14"},
      {"SessionOptions",
       "mode=1 starts=2 plan_from_initial_states=3 max_product_states=4 max_rank=5"},
      {"StartSummary", "state=1 securable=2 rule=3 action=4 guaranteed=5 possible=6"},
      {"CreateRobotRequest", "session_id=1 robot_id=2 state=3 mode=4"},
      {"GetActionRequest",
       "session_id=1 robot_id=2 seq=3 state=4 action=5 mode=6 resync=7"},
      {"RobotUpdate", "session_id=1 robot_id=2 seq=3 state=4 action=5 resync=6"},
      {"ListSessionsRequest", ""},
      {"ListSessionsResponse", "sessions=1"},
      {"ListRobotsRequest", "session_id=1"},
      {"ListRobotsResponse", "robots=1"},
  };
  return *fields;
}

std::string FieldList(const google::protobuf::DescriptorProto& m, size_t at_most) {
  std::vector<std::string> out;
  for (const auto& f : m.field()) {
    if (out.size() < at_most) out.push_back(absl::StrCat(f.name(), "=", f.number()));
  }
  return absl::StrJoin(out, " ");
}

// The contract as it was: today's file without what the probabilities added.
class OldContract {
 public:
  OldContract() {
    const google::protobuf::FileDescriptor* file = v1::Decision::descriptor()->file();
    for (int i = 0; i < file->dependency_count(); ++i) Load(file->dependency(i));
    FileDescriptorProto old;
    file->CopyTo(&old);
    auto* messages = old.mutable_message_type();
    for (int i = messages->size() - 1; i >= 0; --i) {
      const std::string& name = messages->Get(i).name();
      if (name == "ProbabilityBounds" || name == "NodeProbability") {
        messages->DeleteSubrange(i, 1);
      }
    }
    for (auto& m : *messages) {
      auto it = OldFields().find(m.name());
      if (it == OldFields().end()) continue;
      const size_t count = std::count(it->second.begin(), it->second.end(), '=');
      EXPECT_EQ(FieldList(m, count), it->second) << m.name();
      EXPECT_GT(static_cast<size_t>(m.field_size()), count) << m.name() << " grew";
      m.mutable_field()->DeleteSubrange(static_cast<int>(count),
                                        m.field_size() - static_cast<int>(count));
    }
    for (auto& e : *old.mutable_enum_type()) {
      if (e.name() != "Mode") continue;
      EXPECT_EQ(e.value(e.value_size() - 1).name(), "MODE_MAX_PROBABILITY");
      e.mutable_value()->RemoveLast();
    }
    file_ = pool_.BuildFile(old);
  }

  // A file the contract imports, after its own imports.
  void Load(const google::protobuf::FileDescriptor* file) {
    if (pool_.FindFileByName(file->name()) != nullptr) return;
    for (int i = 0; i < file->dependency_count(); ++i) Load(file->dependency(i));
    FileDescriptorProto proto;
    file->CopyTo(&proto);
    EXPECT_NE(pool_.BuildFile(proto), nullptr) << file->name();
  }

  // A message of the old contract (null if it did not build).
  std::unique_ptr<google::protobuf::Message> New(const std::string& name) {
    if (file_ == nullptr) return nullptr;
    const google::protobuf::Descriptor* d = file_->FindMessageTypeByName(name);
    if (d == nullptr) return nullptr;
    return std::unique_ptr<google::protobuf::Message>(factory_.GetPrototype(d)->New());
  }

 private:
  DescriptorPool pool_;
  const google::protobuf::FileDescriptor* file_ = nullptr;
  google::protobuf::DynamicMessageFactory factory_;
};

TEST(ProtoCompatibility, OldClientsReadNewDecisionsAndKeepTheNewFields) {
  OldContract contract;
  v1::Decision decision;
  decision.set_state("(x=0,y=0,battery=2)");
  decision.set_rule(v1::RULE_SPI);
  decision.set_action("north");
  decision.add_improvement_targets("{D}");
  decision.set_explanation("improvement with probability 0.50");
  decision.mutable_improvement_probability()->set_lower(0.5);
  decision.mutable_improvement_probability()->set_upper(0.5000001);
  v1::NodeProbability* n = decision.add_node_probabilities();
  n->set_node("{D}");
  n->mutable_probability()->set_lower(0.25);
  const std::string bytes = decision.SerializeAsString();

  std::unique_ptr<google::protobuf::Message> old = contract.New("Decision");
  ASSERT_NE(old, nullptr);
  ASSERT_TRUE(old->ParseFromString(bytes));
  const google::protobuf::Reflection* r = old->GetReflection();
  const google::protobuf::Descriptor* d = old->GetDescriptor();
  EXPECT_EQ(r->GetString(*old, d->FindFieldByName("state")), decision.state());
  EXPECT_EQ(r->GetString(*old, d->FindFieldByName("action")), "north");
  EXPECT_EQ(r->GetEnumValue(*old, d->FindFieldByName("rule")), v1::RULE_SPI);
  EXPECT_EQ(r->GetRepeatedString(*old, d->FindFieldByName("improvement_targets"), 0),
            "{D}");
  EXPECT_EQ(d->FindFieldByName("improvement_probability"), nullptr);
  EXPECT_FALSE(r->GetUnknownFields(*old).empty());
  // Passed on (a proxy, a store of the old version), nothing is lost.
  v1::Decision back;
  ASSERT_TRUE(back.ParseFromString(old->SerializeAsString()));
  EXPECT_EQ(back.SerializeAsString(), bytes);
}

TEST(ProtoCompatibility, OldRequestsMeanWhatTheyMeant) {
  OldContract contract;
  std::unique_ptr<google::protobuf::Message> request = contract.New("GetActionRequest");
  ASSERT_NE(request, nullptr);
  const google::protobuf::Reflection* r = request->GetReflection();
  const google::protobuf::Descriptor* d = request->GetDescriptor();
  r->SetString(request.get(), d->FindFieldByName("session_id"), "s-1");
  r->SetString(request.get(), d->FindFieldByName("state"), "x=0,y=0,battery=2");
  r->SetEnumValue(request.get(), d->FindFieldByName("mode"), v1::MODE_ALLOW_POSITIVE);
  v1::GetActionRequest now;
  ASSERT_TRUE(now.ParseFromString(request->SerializeAsString()));
  EXPECT_EQ(now.session_id(), "s-1");
  EXPECT_EQ(now.mode(), v1::MODE_ALLOW_POSITIVE);
  EXPECT_FALSE(now.with_node_probabilities());

  std::unique_ptr<google::protobuf::Message> options = contract.New("SessionOptions");
  ASSERT_NE(options, nullptr);
  options->GetReflection()->SetInt32(
      options.get(), options->GetDescriptor()->FindFieldByName("max_rank"), 3);
  v1::SessionOptions read;
  ASSERT_TRUE(read.ParseFromString(options->SerializeAsString()));
  EXPECT_EQ(read.max_rank(), 3);
  EXPECT_FALSE(read.improvement_probabilities());
  EXPECT_FALSE(read.node_probabilities());
  EXPECT_EQ(read.probability_epsilon(), 0);  // the server's default, 1e-6
}

TEST(ProtoCompatibility, OldListRequestsAskForEverythingAndOldClientsSkipTheToken) {
  OldContract contract;
  std::unique_ptr<google::protobuf::Message> request = contract.New("ListRobotsRequest");
  ASSERT_NE(request, nullptr);
  request->GetReflection()->SetString(
      request.get(), request->GetDescriptor()->FindFieldByName("session_id"), "s-1");
  v1::ListRobotsRequest now;
  ASSERT_TRUE(now.ParseFromString(request->SerializeAsString()));
  EXPECT_EQ(now.session_id(), "s-1");
  EXPECT_EQ(now.page_size(), 0);  // with no token: everything that fits (list_pages.h)
  EXPECT_EQ(now.page_token(), "");
  std::unique_ptr<google::protobuf::Message> sessions =
      contract.New("ListSessionsRequest");
  ASSERT_NE(sessions, nullptr);
  EXPECT_EQ(sessions->GetDescriptor()->field_count(), 0);

  v1::ListRobotsResponse page;
  page.add_robots()->set_robot_id("r1");
  page.add_robots()->set_robot_id("r2");
  page.set_next_page_token("AQIDcy0xAnIyAAAAAA");
  std::unique_ptr<google::protobuf::Message> old = contract.New("ListRobotsResponse");
  ASSERT_NE(old, nullptr);
  ASSERT_TRUE(old->ParseFromString(page.SerializeAsString()));
  const google::protobuf::FieldDescriptor* robots =
      old->GetDescriptor()->FindFieldByName("robots");
  ASSERT_NE(robots, nullptr);
  EXPECT_EQ(old->GetReflection()->FieldSize(*old, robots), 2);
  EXPECT_EQ(old->GetDescriptor()->FindFieldByName("next_page_token"), nullptr);
  EXPECT_FALSE(old->GetReflection()->GetUnknownFields(*old).empty());
}

}  // namespace
}  // namespace opportune::server
