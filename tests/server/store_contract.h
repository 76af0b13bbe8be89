// What every SessionStore promises about robot writes, checked the same way on each
// (store_test: memory and SQLite; redis_test: Redis): compare-and-set on incarnation
// and seq, batches all or nothing, creations idempotent for their own incarnation.
#ifndef OPPORTUNE_TESTS_SERVER_STORE_CONTRACT_H_
#define OPPORTUNE_TESTS_SERVER_STORE_CONTRACT_H_

#include <string>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"
#include "server/session_store.h"

namespace opportune::testing {

inline server::StoredRobot ContractRobot(const std::string& id, uint64_t incarnation,
                                         uint64_t seq) {
  server::StoredRobot r;
  r.session_id = "contract";
  r.robot_id = id;
  r.incarnation = incarnation;
  r.seq = seq;
  r.model_state = 3;
  r.aim = -1;
  r.last_response =
      absl::StrCat("answer ", incarnation, ":", seq, std::string("\0\xff", 2));
  return r;
}

inline void CheckRobotWriteContract(server::SessionStore& store) {
  using server::RobotWrite;
  using Code = absl::StatusCode;
  ASSERT_TRUE(store.PutSession({"contract", "alpha", 1, "a"}).ok());
  // The largest incarnations survive the round trip (SQLite keeps signed 64 bits).
  const uint64_t big = ~uint64_t{0} - 5;
  ASSERT_TRUE(store.CreateRobot(ContractRobot("r1", big, 0)).ok());
  ASSERT_TRUE(store.CreateRobot(ContractRobot("r2", 7, 0)).ok());
  EXPECT_EQ(store.LoadRobot("contract", "r1")->incarnation, big);

  // A creation stored again (a retry whose first reply was lost) is the same one;
  // another incarnation of the id is refused.
  EXPECT_TRUE(store.CreateRobot(ContractRobot("r2", 7, 0)).ok());
  EXPECT_EQ(store.CreateRobot(ContractRobot("r2", 8, 0)).code(), Code::kAlreadyExists);
  // A robot of a session that is gone (deleted while the creation was on its way).
  server::StoredRobot orphan = ContractRobot("r9", 1, 0);
  orphan.session_id = "gone";
  EXPECT_EQ(store.CreateRobot(orphan).code(), Code::kNotFound);

  // Several robots in one commit.
  absl::Status s = store.UpdateRobots({RobotWrite{ContractRobot("r1", big, 2), 0},
                                       RobotWrite{ContractRobot("r2", 7, 1), 0}});
  ASSERT_TRUE(s.ok()) << s;
  EXPECT_EQ(store.LoadRobot("contract", "r1")->seq, 2u);
  EXPECT_EQ(store.LoadRobot("contract", "r1")->last_response,
            ContractRobot("r1", big, 2).last_response);
  EXPECT_EQ(store.LoadRobot("contract", "r2")->seq, 1u);
  // A second writer that read the same seq loses, even with the very same write.
  EXPECT_EQ(store.UpdateRobot(ContractRobot("r2", 7, 1), 0).code(), Code::kAborted);
  EXPECT_EQ(store.UpdateRobots({RobotWrite{ContractRobot("r1", big, 2), 0}}).code(),
            Code::kAborted);

  // One lost compare-and-set: nothing written, the robot named.
  s = store.UpdateRobots({RobotWrite{ContractRobot("r1", big, 3), 2},
                          RobotWrite{ContractRobot("r2", 7, 9), 5}});
  EXPECT_EQ(s.code(), Code::kAborted) << s;
  EXPECT_NE(s.message().find("r2"), absl::string_view::npos) << s;
  EXPECT_EQ(store.LoadRobot("contract", "r1")->seq, 2u);

  // The incarnation is part of the compare-and-set: r2 deleted and created again
  // (seq 0 as before) refuses a write meant for the robot before.
  ASSERT_TRUE(store.DeleteRobot("contract", "r2").ok());
  EXPECT_EQ(store.UpdateRobot(ContractRobot("r2", 7, 1), 0).code(), Code::kNotFound);
  ASSERT_TRUE(store.CreateRobot(ContractRobot("r2", 11, 0)).ok());
  s = store.UpdateRobot(ContractRobot("r2", 7, 1), 0);
  EXPECT_EQ(s.code(), Code::kAborted) << s;
  s = store.UpdateRobots({RobotWrite{ContractRobot("r1", big, 3), 2},
                          RobotWrite{ContractRobot("r2", 7, 1), 0}});
  EXPECT_EQ(s.code(), Code::kAborted) << s;
  EXPECT_EQ(store.LoadRobot("contract", "r1")->seq, 2u);
  EXPECT_EQ(store.LoadRobot("contract", "r2")->incarnation, 11u);
  EXPECT_EQ(store.LoadRobot("contract", "r2")->seq, 0u);
  EXPECT_TRUE(store.UpdateRobot(ContractRobot("r2", 11, 1), 0).ok());

  // A robot deleted meanwhile: NOT_FOUND, nothing written.
  ASSERT_TRUE(store.DeleteRobot("contract", "r2").ok());
  s = store.UpdateRobots({RobotWrite{ContractRobot("r1", big, 3), 2},
                          RobotWrite{ContractRobot("r2", 11, 2), 1}});
  EXPECT_EQ(s.code(), Code::kNotFound) << s;
  EXPECT_EQ(store.LoadRobot("contract", "r1")->seq, 2u);
  EXPECT_TRUE(store.UpdateRobots({}).ok());
  EXPECT_TRUE(store.Check().ok());
}

}  // namespace opportune::testing

#endif  // OPPORTUNE_TESTS_SERVER_STORE_CONTRACT_H_
