# One section per stage; a stage's notebook mirrors its section in its `parameters` cell.
acquire:
  # "virtual" simulates the embedded default participant; a folder path imports a lab's
  # recordings in the raw data contract (design.md), e.g. /data/elsa/P03
  source: virtual
  participant_id: VP01      # virtual only: folder name under data/raw/
  seed: 20240601            # every random draw of the simulation
  n_blocks: 53              # Section 7.1.3: 52 real transitions
  cycles_per_block: 60      # Section 7.1.2
  rated_cycles: 15          # ratings collected over the last 15 cycles of a block
  mass_kg: 75.0
  speed_kmh: 1.0            # the speed of the bundled healthy reference
  side: right
  sample_rate_hz: 500.0
  corruption_scale: 1.0     # x default rates of missed/double heel strikes and dropouts
  max_nan_run_s: 0.5        # longest run of empty samples accepted on import
