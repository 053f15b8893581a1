#include "server/scheduling/memory_budget.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

namespace depth::server {
namespace {

void WaitUntilWaiting(const MemoryBudget& budget, int n) {
  while (budget.waiting() != n) std::this_thread::yield();
}

TEST(MemoryBudgetTest, ReservationsHoldTheirBytesUntilReleased) {
  MemoryBudget budget(100);
  {
    MemoryReservation a = budget.Reserve(30);
    MemoryReservation b = budget.Reserve(70);
    EXPECT_EQ(budget.in_use(), 100);
    b.ShrinkTo(20);
    EXPECT_EQ(budget.in_use(), 50);
    MemoryReservation moved = std::move(a);
    EXPECT_EQ(budget.in_use(), 50);
  }
  EXPECT_EQ(budget.in_use(), 0);
  EXPECT_EQ(budget.peak_in_use(), 100);
  EXPECT_TRUE(budget.Fits(100));
  EXPECT_FALSE(budget.Fits(101));
}

TEST(MemoryBudgetTest, AReservationWaitsForRoomAndIsNeverOvertakenBySmallerOnes) {
  MemoryBudget budget(100);
  MemoryReservation held = budget.Reserve(60);
  std::atomic<int> order{0};
  int big_rank = 0, small_rank = 0;
  std::thread big([&] {
    MemoryReservation r = budget.Reserve(80);
    big_rank = ++order;
  });
  WaitUntilWaiting(budget, 1);
  // 30 would fit beside the 60 held, but the 80 came first.
  std::thread small([&] {
    MemoryReservation r = budget.Reserve(30);
    small_rank = ++order;
  });
  WaitUntilWaiting(budget, 2);
  EXPECT_EQ(order.load(), 0);
  held.Release();
  big.join();
  small.join();
  EXPECT_EQ(big_rank, 1);
  EXPECT_EQ(small_rank, 2);
  EXPECT_LE(budget.peak_in_use(), 100);
}

TEST(MemoryBudgetTest, LimitToLowersTheCapacityAndWaitersWaitForTheNewOne) {
  MemoryBudget budget(100);
  budget.LimitTo(200);  // never raised
  EXPECT_EQ(budget.capacity(), 100);
  MemoryReservation held = budget.Reserve(60);
  budget.LimitTo(80);
  EXPECT_EQ(budget.capacity(), 80);
  EXPECT_FALSE(budget.Fits(81));
  EXPECT_EQ(budget.in_use(), 60);  // what is held stays
  std::atomic<bool> granted{false};
  // 30 fitted beside the 60 under the old capacity, not under the new one.
  std::thread waiter([&] {
    MemoryReservation r = budget.Reserve(30);
    granted = true;
  });
  WaitUntilWaiting(budget, 1);
  EXPECT_FALSE(granted.load());
  held.ShrinkTo(50);
  waiter.join();
  EXPECT_TRUE(granted.load());
  budget.LimitTo(0);  // not a capacity: ignored
  EXPECT_EQ(budget.capacity(), 80);

  MemoryBudget unlimited(0);
  unlimited.LimitTo(10);  // admission off stays off
  EXPECT_FALSE(unlimited.limited());
}

TEST(MemoryBudgetTest, WithoutALimitEverythingIsGrantedAtOnce) {
  MemoryBudget budget(0);
  MemoryReservation a = budget.Reserve(int64_t{1} << 40);
  MemoryReservation b = budget.Reserve(int64_t{1} << 40);
  EXPECT_TRUE(budget.Fits(int64_t{1} << 50));
  EXPECT_EQ(budget.in_use(), int64_t{2} << 40);
}

}  // namespace
}  // namespace depth::server
