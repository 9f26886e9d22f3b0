#!/usr/bin/env bash
# Every GPU check and benchmark of the project, results to $OUT (or ./gpu-out), from the
# repository root:
#   bash benchmarks/run_all_gpu.sh [GROUP...]
# Groups: tests env depth train profile (default: all five, in that order), and two selections:
# `targets` (the GPU tests of the captured steps; the contact switches and coarser hulls against
# speed and grasp hold; the env's kernel profile, env steps/s and the planner with and without
# candidate grouping; the planner in float32; the teacher; the planner's sync audit; depth at
# 16,384 x 64) and `levers` (the planner as configured and on the cheapest contacts, their hold
# rates, the planner in float32). `campaign` and `leg` train the teacher of record in legs
# (dexhier.training.legs), the first followed by the round objects' physics check; a leg trains
# LEG_MINUTES (default: STEP_TIMEOUT) and stops in time to checkpoint 10 s before STEP_TIMEOUT,
# start-up included (--limit-minutes).
# `candidate` trains a fresh teacher beside the record with the overrides CANDIDATE_OVERRIDES
# (named CANDIDATE), for an A/B against it at equal frames. `checks` runs what the CPU suite cannot: the
# GPU tests, one NCCL rank, the depth benchmark.
# Each step runs even if an earlier one failed, under its own time limit (STEP_TIMEOUT seconds,
# default 480); the summary lists the exit codes. STEPS="name ..." runs only the named steps of
# the groups. DEXHIER_GIT_REV=<rev> names the revision where the tree has no .git.
set -u
out=${OUT:-gpu-out}; mkdir -p "$out"
export PYTHONUNBUFFERED=1 WANDB_MODE=${WANDB_MODE:-offline}
groups=${*:-tests env depth train profile}
limit=${STEP_TIMEOUT:-480}
leg_minutes=${LEG_MINUTES:-$(awk "BEGIN {print $limit / 60}")}
leg_limit=$(awk "BEGIN {print ($limit - 10) / 60}")
declare -A rc=()
run() {
  local name=$1; shift
  if [ -n "${STEPS:-}" ] && [[ " $STEPS " != *" $name "* ]]; then return; fi
  echo "== $name: $*"; local t0=$SECONDS
  timeout "$limit" "$@" > "$out/$name.log" 2>&1; rc[$name]=$?
  tail -n 8 "$out/$name.log" | grep -v '^Module'; echo "   ($name: $((SECONDS - t0)) s, rc ${rc[$name]})"
}
for g in $groups; do
  case $g in
    tests) run gpu_tests python -m pytest -q -m gpu tests ;;
    env)
      run env_throughput python benchmarks/env_throughput.py --device cuda --worlds 4096 16384 --out "$out"
      run env_solver_10_5 python benchmarks/env_throughput.py --device cuda --worlds 16384 --iterations 10 --ls-iterations 5 --tag solver-10-5 --out "$out"
      run profile_env python benchmarks/profile_env.py --device cuda --worlds 16384 --out "$out" ;;
    depth)
      run depth_throughput python benchmarks/depth_throughput.py --device cuda --fast-math --out "$out"
      run depth_points_512 python benchmarks/depth_throughput.py --device cuda --points 512 --worlds 16384 --resolutions 64 --skip-mujoco --tag points-512 --out "$out"
      run profile_env_depth python benchmarks/profile_env.py --device cuda --worlds 16384 --depth --out "$out" ;;
    train)
      # the full presets graph the PPO step; the eager planner row keeps the comparison in one run
      run train_teacher python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages teacher --out "$out/teacher"
      run train_planner python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --out "$out/planner"
      run train_planner_eager python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --no-ppo-cuda-graph --out "$out/planner-eager"
      run train_planner_fp32 python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --skill-autocast none --no-tf32 --out "$out/planner-fp32" ;;
    profile)
      # eager updates, for the kernel breakdown (graphed ones show one replay)
      run profile_update python benchmarks/profile_update.py --device cuda --num-worlds 16384 --stage teacher --no-ppo-cuda-graph --out "$out"
      run profile_update_planner python benchmarks/profile_update.py --device cuda --num-worlds 16384 --stage planner --depth --no-ppo-cuda-graph --out "$out"
      run sync_audit_planner python benchmarks/sync_audit.py --device cuda --num-worlds 16384 --stage planner --depth --out "$out" ;;
    targets)
      # the GPU tests of the captured steps first, then the physics levers
      run gpu_tests_new python -m pytest -q tests -k "fast_math or phase_clock or planner_actor_samples or captured_substep"
      run physics_hull python benchmarks/physics_variants.py --device cuda --worlds 16384 --variants default ungrouped_candidates hull_32 no_multiccd_no_self_collision --tag hull --out "$out"
      run profile_env python benchmarks/profile_env.py --device cuda --worlds 16384 --out "$out"
      run profile_env_ungrouped python benchmarks/profile_env.py --device cuda --worlds 16384 --no-group-candidates --out "$out"
      run env_throughput python benchmarks/env_throughput.py --device cuda --worlds 16384 --out "$out"
      run env_ungrouped python benchmarks/env_throughput.py --device cuda --worlds 16384 --no-group-candidates --tag ungrouped --out "$out"
      run train_planner python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --out "$out/planner"
      run train_planner_ungrouped python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --no-group-candidates --out "$out/planner-ungrouped"
      # the planner on the cheapest contact setup physics_hull measures the hold rate of
      run train_planner_fast_contacts python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --override env.scene.multiccd=false --override env.scene.hand.self_collision=false --out "$out/planner-fast-contacts"
      run train_planner_fp32 python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --skill-autocast none --no-tf32 --out "$out/planner-fp32"
      run train_teacher python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages teacher --out "$out/teacher"
      run sync_audit_planner python benchmarks/sync_audit.py --device cuda --num-worlds 16384 --stage planner --depth --out "$out"  # the policy forward at the target size
      run depth_16384_64 python benchmarks/depth_throughput.py --device cuda --worlds 16384 --resolutions 64 --fast-math --skip-mujoco --tag targets --out "$out" ;;
    levers)
      # the planner as configured (grouped candidates on CUDA, bf16 skill, TF32), on the
      # cheapest contacts, their hold rate, all in float32
      run train_planner python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --out "$out/planner"
      run train_planner_fast_contacts python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --override env.scene.multiccd=false --override env.scene.hand.self_collision=false --out "$out/planner-fast-contacts"
      run physics_hold python benchmarks/physics_variants.py --device cuda --worlds 16384 --variants default no_multiccd_no_self_collision ungrouped_candidates --hold-sample 8 --tag hold --out "$out"
      run train_planner_fp32 python benchmarks/train_throughput.py --device cuda --num-worlds 16384 --stages planner --depth --skill-autocast none --no-tf32 --out "$out/planner-fp32" ;;
    campaign)
      # a lease's first call: a leg of the teacher of record into $out/skill_teacher, then the
      # round objects' collision primitives against their hulls and the elliptic friction cones
      # against the default pyramidal ones (speed and hold; STEPS=physics_round runs it alone)
      run teacher_leg python -m dexhier.training.legs skill_teacher --minutes "$leg_minutes" --limit-minutes "$leg_limit" --work /root/runs/skill_teacher --export "$out/skill_teacher"
      run physics_round python benchmarks/physics_variants.py --device cuda --worlds 16384 --variants default hull_round_objects elliptic_impratio_10 --hold-sample 16 --tag round --out "$out" ;;
    checks)
      # what no CPU test covers: the GPU tests, one NCCL rank of the teacher under torchrun, the
      # depth renderer's speed and accuracy
      run gpu_tests python -m pytest -q -m gpu tests
      run nccl_1rank python -m torch.distributed.run --standalone --nproc-per-node 1 experiments/train_skill_teacher.py preset=full max_minutes=1 logger=csv progress=false out_dir=/root/runs/nccl_1rank
      run depth_holes python benchmarks/depth_throughput.py --device cuda --fast-math --skip-mujoco --tag holes --out "$out" ;;
    leg)
      # one more leg of a stage of record (LEG_STAGE, default skill_teacher)
      stage=${LEG_STAGE:-skill_teacher}
      run "${stage}_leg" python -m dexhier.training.legs "$stage" --minutes "$leg_minutes" --limit-minutes "$leg_limit" --work "/root/runs/$stage" --export "$out/$stage" ;;
    candidate)
      # a fresh teacher beside the record, trained with the hydra overrides CANDIDATE_OVERRIDES
      # (words; default, with CANDIDATE unset: elliptic friction cones with impratio 10, as
      # physics_variants' elliptic_impratio_10) in /root/runs/teacher_$CANDIDATE; it resumes in the
      # next call, and its checkpoint, curve and config go to $out/teacher_$CANDIDATE
      if [ -n "${CANDIDATE_OVERRIDES+set}" ] && [ -z "${CANDIDATE:-}" ]; then
        echo "CANDIDATE_OVERRIDES needs a CANDIDATE name (its run folder; resume=auto would continue another run)"; exit 2
      fi
      read -ra overrides <<< "${CANDIDATE_OVERRIDES-env.scene.cone=elliptic env.scene.impratio=10}"
      name=teacher_${CANDIDATE:-elliptic}; cand=/root/runs/$name
      run "$name" python experiments/train_skill_teacher.py preset=full out_dir="$cand" resume=auto \
        max_minutes="$leg_minutes" stop_by="$(( $(date +%s) + limit - 55 ))" logger=csv progress=false \
        "${overrides[@]}"
      mkdir -p "$out/$name" && cp "$cand"/latest.pt "$cand"/curve.csv "$cand"/config.yaml "$out/$name/" ;;
    *) echo "unknown group $g (tests env depth train profile targets levers campaign checks leg candidate)"; exit 2 ;;
  esac
done
if [ ${#rc[@]} -eq 0 ]; then echo "no step ran: STEPS=\"${STEPS:-}\" names none of the groups' steps ($groups)"; exit 2; fi
echo "== exit codes"; for k in "${!rc[@]}"; do echo "$k ${rc[$k]}"; done

