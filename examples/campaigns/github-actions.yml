# A campaign on GitHub Actions: the runs in four shards (a matrix), then one job that merges
# their outputs into the summary, report and JUnit file of the whole campaign.
name: campaign
on:
  workflow_dispatch:
  schedule:
    - cron: "0 3 * * *"
jobs:
  shard:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        shard: [0, 1, 2, 3]
    env:
      T3_SHARD_INDEX: ${{ strategy.job-index }}
      T3_SHARD_COUNT: ${{ strategy.job-total }}
    steps:
      - uses: actions/checkout@v4
      - run: cargo build --release -p t3-daemon --bin t3d
      - name: Fly this shard (exit 1, a failed run, is a result for the merge to judge)
        run: >-
          target/release/t3d mission campaign examples/campaigns/square-wind-imu.toml
          --shard auto --out out/shard-${{ matrix.shard }} || test $? -eq 1
      - uses: actions/upload-artifact@v4
        with:
          name: campaign-shard-${{ matrix.shard }}
          path: out/shard-${{ matrix.shard }}
  merge:
    needs: shard
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - run: cargo build --release -p t3-daemon --bin t3d
      - uses: actions/download-artifact@v4
        with:
          pattern: campaign-shard-*
          path: shards
      - name: Merge the shards
        run: target/release/t3d mission merge shards/* --out merged --junit merged/junit.xml
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: campaign
          path: merged
