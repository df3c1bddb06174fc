include(GoogleTest)
add_executable(bedtwin_tests
  dem/test_contact_law.cpp
  dem/test_system.cpp
  dem/test_parallel.cpp
  dem/test_scene.cpp
  dem/test_verification.cpp
  dem/test_impact_reference.cpp
  dem/test_mesh.cpp
  dem/test_surface_angle.cpp
  protocol/test_jsonrpc.cpp
  db/test_store.cpp
  analysis/test_benchlog.cpp
  analysis/test_loading.cpp
  analysis/test_track_model.cpp
  analysis/test_diagnosis_blind.cpp
  analysis/test_confirm.cpp
  common/test_folder_lock.cpp
  mfbd/test_hex8.cpp
  mfbd/test_rail.cpp
  mfbd/test_modal.cpp
  coupling/test_coupling.cpp
  coupling/test_rails.cpp
  coupling/test_set_aside.cpp
  bed/test_stones.cpp
  bed/test_calibrate.cpp
  bed/test_builder.cpp
  bed/test_probes.cpp
  paper/test_paper.cpp
)
target_link_libraries(bedtwin_tests PRIVATE bedtwin_paper bedtwin_probes bedtwin_bed bedtwin_coupling bedtwin_verify bedtwin_mfbd bedtwin_dem bedtwin_protocol bedtwin_db bedtwin_analysis GTest::gtest_main nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
target_compile_definitions(bedtwin_tests PRIVATE BEDTWIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(bedtwin_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

add_test(NAME cli_version COMMAND bedtwin --version)
set_tests_properties(cli_version PROPERTIES PASS_REGULAR_EXPRESSION "bedtwin [0-9]+\\.[0-9]+\\.[0-9]+")
add_test(NAME cli_dem_example COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=2
         $<TARGET_FILE:bedtwin> dem ${PROJECT_SOURCE_DIR}/examples/dem/clump-settle.json
         --steps 2000 --out ${CMAKE_BINARY_DIR}/test-out/clump-settle --quiet --json)
set_tests_properties(cli_dem_example PROPERTIES PASS_REGULAR_EXPRESSION "\"spheres\": [1-9]")
# The Chung & Ooi rebound curves as a figure and a table: a PNG and every point of the ten curves.
add_test(NAME cli_verify_plots COMMAND bash -c "rm -rf \"$1\" && \"$0\" verify --filter dem/chung_ooi_4 --plots \"$1\" > /dev/null && \
  head -c 8 \"$1/chung-ooi.png\" | od -An -c | grep -q 'P   N   G' && \
  test $(grep -c ',dem,' \"$1/chung-ooi.csv\") -eq 92 && test $(grep -c ',reference,' \"$1/chung-ooi.csv\") -eq 600 && echo plots-ok"
         $<TARGET_FILE:bedtwin> ${CMAKE_BINARY_DIR}/test-out/verify-plots)
set_tests_properties(cli_verify_plots PROPERTIES PASS_REGULAR_EXPRESSION "plots-ok")
# The dense-bed speed case is ../shared/bench/dense-bed.md's (26,528 spheres, two threads here),
# shortened to 200 settling and 20 timed steps: it prints the figures a side-by-side comparison
# needs, the timed phase's neighbour-list rebuilds among them.
add_test(NAME cli_bench_dense_bed_short COMMAND bedtwin bench dem --case dense-bed --settle-steps 200 --steps 20 --threads 2 --quiet --json)
set_tests_properties(cli_bench_dense_bed_short PROPERTIES PROCESSORS 2
                     PASS_REGULAR_EXPRESSION "\"rebuilds\":[0-9]+,\"settle_steps\":200,.*\"spheres\":26528,\"steps\":20,\"thread_round_trip_after_ns\":[0-9.eE+-]+,\"thread_round_trip_before_ns\":[0-9.eE+-]+,\"threads\":2,")
add_test(NAME cli_dem_rejects_bad_scene COMMAND bedtwin dem ${PROJECT_SOURCE_DIR}/tests/data/bad-scene.json --quiet)
set_tests_properties(cli_dem_rejects_bad_scene PROPERTIES PASS_REGULAR_EXPRESSION "walls\\[0\\]\\.normal")

# ParaView itself must read what we write (particles, contact network, mesh walls).
add_test(NAME paraview_run_trough COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=2
         $<TARGET_FILE:bedtwin> dem ${PROJECT_SOURCE_DIR}/examples/dem/clump-trough.json
         --steps 12000 --out ${CMAKE_BINARY_DIR}/test-out/paraview --quiet)
set_tests_properties(paraview_run_trough PROPERTIES FIXTURES_SETUP trough_run)
find_program(PVPYTHON pvpython REQUIRED)
add_test(NAME paraview_reads_outputs COMMAND ${PVPYTHON} ${PROJECT_SOURCE_DIR}/tests/paraview/load_outputs.py
         ${CMAKE_BINARY_DIR}/test-out/paraview 3000)
set_tests_properties(paraview_reads_outputs PROPERTIES FIXTURES_REQUIRED trough_run PASS_REGULAR_EXPRESSION "paraview read 3000 spheres")

# The run file's XDMF sidecar opens in ParaView (the worker writes both).
add_test(NAME worker_run_tiny COMMAND $<TARGET_FILE:bedtwin> run ${PROJECT_SOURCE_DIR}/tests/data/programs/tiny.json
         --out ${CMAKE_BINARY_DIR}/test-out/worker-tiny --fresh --threads 2 --files-root ${PROJECT_SOURCE_DIR})
set_tests_properties(worker_run_tiny PROPERTIES FIXTURES_SETUP worker_tiny PASS_REGULAR_EXPRESSION "\"steps\": 6000")
add_test(NAME paraview_reads_run_file COMMAND ${PVPYTHON} ${PROJECT_SOURCE_DIR}/tests/paraview/load_run_file.py
         ${CMAKE_BINARY_DIR}/test-out/worker-tiny 720)
set_tests_properties(paraview_reads_run_file PROPERTIES FIXTURES_REQUIRED worker_tiny PASS_REGULAR_EXPRESSION "paraview read results.xmf: 720 spheres")

add_test(NAME worker_exit_codes COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/worker_exit_codes.sh $<TARGET_FILE:bedtwin>
         ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/test-out/worker-codes)
set_tests_properties(worker_exit_codes PROPERTIES PASS_REGULAR_EXPRESSION "worker exit codes ok")

# A coupled run: a flexible sleeper with a hex8 pad on a sphere bed (docs/coupled-scene.md).
add_test(NAME cli_couple_tiny COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=2 $<TARGET_FILE:bedtwin> couple
         ${PROJECT_SOURCE_DIR}/tests/data/coupled/tiny.json --out ${CMAKE_BINARY_DIR}/test-out/coupled --quiet --json)
set_tests_properties(cli_couple_tiny PROPERTIES FIXTURES_SETUP coupled_run PASS_REGULAR_EXPRESSION "\"coupling_steps\": 2000")
add_test(NAME paraview_reads_coupled COMMAND ${PVPYTHON} ${PROJECT_SOURCE_DIR}/tests/paraview/load_coupled.py
         ${CMAKE_BINARY_DIR}/test-out/coupled 312 1056)
set_tests_properties(paraview_reads_coupled PROPERTIES FIXTURES_REQUIRED coupled_run PASS_REGULAR_EXPRESSION "paraview read the coupled run: 312")
add_test(NAME cli_couple_sprung_pad COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_sprung_pad.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/tiny.json ${CMAKE_BINARY_DIR}/test-out/coupled-sprung)
set_tests_properties(cli_couple_sprung_pad PROPERTIES PASS_REGULAR_EXPRESSION "sprung pad agrees with the bonded pad")
# The flexible sleeper on the suite's saved mini bed (a clump bed), without and with pads.
add_test(NAME cli_couple_on_saved_bed COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_on_saved_bed.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/coupled-saved-bed)
set_tests_properties(cli_couple_on_saved_bed PROPERTIES FIXTURES_REQUIRED mini_bed
                     PASS_REGULAR_EXPRESSION "flexible sleeper on the saved bed carries its load")
add_test(NAME cli_couple_on_saved_bed_resumes COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_resume_saved_bed.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/couple-resume-saved-bed)
set_tests_properties(cli_couple_on_saved_bed_resumes PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "the same series")
add_test(NAME cli_couple_modal_resumes COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_resume_saved_bed.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/couple-resume-modal 16)
set_tests_properties(cli_couple_modal_resumes PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "the same series")
# Three flexible sleepers stepped together on a saved bench3 bed (the suite's mini one).
add_test(NAME cli_bed_build_mini_bench3 COMMAND bedtwin bed build --config ${PROJECT_SOURCE_DIR}/tests/data/bed/mini-bench3.json --cycles 1 --threads 2 --quiet --out ${CMAKE_BINARY_DIR}/test-out/mini-bench3)
set_tests_properties(cli_bed_build_mini_bench3 PROPERTIES FIXTURES_SETUP mini_bench3 PROCESSORS 2
                     PASS_REGULAR_EXPRESSION "bed bench3: [0-9]+ stones.*saved:")
add_test(NAME cli_couple_sleepers_on_saved_bed COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_sleepers_on_saved_bed.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/coupled-sleepers)
set_tests_properties(cli_couple_sleepers_on_saved_bed PROPERTIES FIXTURES_REQUIRED mini_bench3
                     PASS_REGULAR_EXPRESSION "three flexible sleepers on the saved bed carry their loads")
add_test(NAME cli_couple_sleepers_resume COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_resume_sleepers.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/couple-resume-sleepers)
set_tests_properties(cli_couple_sleepers_resume PROPERTIES FIXTURES_REQUIRED mini_bench3
                     PASS_REGULAR_EXPRESSION "three sleepers resumed: the same series and summary")
# Rails over the three (solver/coupling/rails.h): the load carried between them, and resumed.
add_test(NAME cli_couple_rails_on_saved_bed COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_rails_on_saved_bed.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/coupled-rails)
set_tests_properties(cli_couple_rails_on_saved_bed PROPERTIES FIXTURES_REQUIRED "mini_bench3;mini_bed"
                     PASS_REGULAR_EXPRESSION "the rails carry the load between the sleepers")
add_test(NAME cli_couple_rails_resume COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_resume_sleepers.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/couple-resume-rails rails)
set_tests_properties(cli_couple_rails_resume PROPERTIES FIXTURES_REQUIRED mini_bench3
                     PASS_REGULAR_EXPRESSION "three sleepers resumed: the same series and summary")
add_test(NAME cli_couple_program_on_saved_bed COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_program_on_saved_bed.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/on-saved-bed.json ${CMAKE_BINARY_DIR}/test-out
         ${CMAKE_BINARY_DIR}/test-out/coupled-program-saved-bed)
set_tests_properties(cli_couple_program_on_saved_bed PROPERTIES FIXTURES_REQUIRED mini_bed
                     PASS_REGULAR_EXPRESSION "the loading program drives the flexible sleeper on the saved bed")
# The study's cases on the mini bed and two other packings of it, shortened, and their report
# (docs/paper.md): three of the study's four findings decided on the three beds' means.
foreach(seed 8 9)
  add_test(NAME cli_bed_build_mini_seed${seed} COMMAND bedtwin bed build --config ${PROJECT_SOURCE_DIR}/tests/data/bed/mini-bed.json --cycles 1
           --seed ${seed} --threads 1 --quiet --out ${CMAKE_BINARY_DIR}/test-out/mini-bed-seed${seed})
  set_tests_properties(cli_bed_build_mini_seed${seed} PROPERTIES FIXTURES_SETUP mini_bed_packings PASS_REGULAR_EXPRESSION "bed slice: [0-9]+ stones.*saved:")
endforeach()
add_test(NAME cli_paper_mini COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/paper_mini.sh
         $<TARGET_FILE:bedtwin> ${CMAKE_BINARY_DIR}/test-out/mini-bed ${CMAKE_BINARY_DIR}/test-out/paper-mini
         ${CMAKE_BINARY_DIR}/test-out/mini-bed-seed8 ${CMAKE_BINARY_DIR}/test-out/mini-bed-seed9)
set_tests_properties(cli_paper_mini PROPERTIES FIXTURES_REQUIRED "mini_bed;mini_bed_packings" PASS_REGULAR_EXPRESSION "the paper cases and their report")
add_test(NAME cli_couple_refuses_unstable COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/coupled_refuses_unstable.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/tests/data/coupled/tiny.json ${CMAKE_BINARY_DIR}/test-out/coupled-unstable)
set_tests_properties(cli_couple_refuses_unstable PROPERTIES PASS_REGULAR_EXPRESSION "refused as expected")

# A run into a folder another process writes is refused naming it, the folder untouched.
add_test(NAME cli_refuses_a_held_folder COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/folder_lock.sh $<TARGET_FILE:bedtwin>
         ${PROJECT_SOURCE_DIR}/tests/data/coupled/tiny.json ${CMAKE_BINARY_DIR}/test-out/folder-lock
         ${PROJECT_SOURCE_DIR}/examples/dem/clump-settle.json)
set_tests_properties(cli_refuses_a_held_folder PROPERTIES PASS_REGULAR_EXPRESSION "refused a held folder")

# A coupled run stopped twice by SIGTERM and continued equals the uninterrupted run.
add_test(NAME cli_couple_resumes COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_resume.sh $<TARGET_FILE:bedtwin>
         ${PROJECT_SOURCE_DIR}/tests/data/coupled/tiny.json ${CMAKE_BINARY_DIR}/test-out/couple-resume)
set_tests_properties(cli_couple_resumes PROPERTIES PASS_REGULAR_EXPRESSION "the same series")
# The same with monitoring points of the scene's own and a lagging actuator (load.lag, load.gain):
# a resumed run keeps their stones and zero, and the lagged force, to the bit.
add_test(NAME cli_couple_with_points_resumes COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/couple_resume.sh $<TARGET_FILE:bedtwin>
         ${PROJECT_SOURCE_DIR}/tests/data/coupled/tiny-points.json ${CMAKE_BINARY_DIR}/test-out/couple-points-resume)
set_tests_properties(cli_couple_with_points_resumes PROPERTIES PASS_REGULAR_EXPRESSION "the same series")
# SIGTERM makes `bedtwin dem` write its checkpoint and exit with status 3; --restart finishes it.
add_test(NAME cli_dem_sigterm_checkpoints COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/sigterm_restart.sh
         $<TARGET_FILE:bedtwin> ${PROJECT_SOURCE_DIR}/examples/dem/clump-settle.json ${CMAKE_BINARY_DIR}/test-out/sigterm)
set_tests_properties(cli_dem_sigterm_checkpoints PROPERTIES PASS_REGULAR_EXPRESSION "resumed to step 15000")

# End to end against a real bedtwin-server on an ephemeral port (tests/e2e). Debian's python3
# (h5py, numpy), not whatever python3 comes first on PATH.
set(BEDTWIN_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with h5py and numpy for the end-to-end tests")
foreach(t service http dashboard measurements crash_resume malformed load diagnosis beds)
  add_test(NAME e2e_${t} COMMAND ${CMAKE_COMMAND} -E env BEDTWIN_BIN=$<TARGET_FILE_DIR:bedtwin-server>
           BEDTWIN_SOURCE=${PROJECT_SOURCE_DIR} BEDTWIN_TEST_OUT=${CMAKE_BINARY_DIR}/test-out PYTHONDONTWRITEBYTECODE=1
           ${BEDTWIN_PYTHON} -W ignore::ResourceWarning ${PROJECT_SOURCE_DIR}/tests/e2e/test_${t}.py)
  set_tests_properties(e2e_${t} PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE)
endforeach()

# libFuzzer (clang) on the message codec and dispatcher: the stored corpus, then 20 s of new inputs.
find_program(CLANGXX clang++ REQUIRED)
add_test(NAME fuzz_dispatcher COMMAND bash ${PROJECT_SOURCE_DIR}/tests/fuzz/run.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(fuzz_dispatcher PROPERTIES TIMEOUT 300 PASS_REGULAR_EXPRESSION "fuzzing finished without a crash")

# The shipped example bench log: diagnose names its hidden cause and writes the report.
add_test(NAME cli_diagnose_example COMMAND $<TARGET_FILE:bedtwin> diagnose ${PROJECT_SOURCE_DIR}/examples/bench-logs/usp-20mpa-run3
         --report ${CMAKE_BINARY_DIR}/test-out/diagnose-example --quiet)
set_tests_properties(cli_diagnose_example PROPERTIES PASS_REGULAR_EXPRESSION "cause: compliant subgrade under the ballast")
# Bad input to the analysis commands: a clear error naming the problem, exit status 2.
add_test(NAME cli_diagnose_rejects_broken_log COMMAND bash -c
         "$<TARGET_FILE:bedtwin> diagnose ${PROJECT_SOURCE_DIR}/tests/data/bench-logs/minimal --quiet; echo status=$?")
set_tests_properties(cli_diagnose_rejects_broken_log PROPERTIES PASS_REGULAR_EXPRESSION "status=2")
add_test(NAME cli_synth_rejects_unknown_effect COMMAND bash -c
         "$<TARGET_FILE:bedtwin> synth-bench --effect crushing --out ${CMAKE_BINARY_DIR}/test-out/x 2>&1; echo status=$?")
set_tests_properties(cli_synth_rejects_unknown_effect PROPERTIES PASS_REGULAR_EXPRESSION "unknown effect 'crushing'.*status=2")

# Bench-scenario building blocks (docs/bed.md): template stones, calibration tests.
add_test(NAME cli_stones_rejects_open_mesh COMMAND bedtwin stones --mesh ${PROJECT_SOURCE_DIR}/tests/data/stones/open-box.obj)
set_tests_properties(cli_stones_rejects_open_mesh PROPERTIES PASS_REGULAR_EXPRESSION "open-box.obj: the mesh is not closed")
# The JSON a lab engineer scripts against (whether it meets the target is the verify cases' job).
add_test(NAME cli_calibrate_drop_json COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=2 $<TARGET_FILE:bedtwin> calibrate drop --e 0.9 --json)
set_tests_properties(cli_calibrate_drop_json PROPERTIES PASS_REGULAR_EXPRESSION "\"pass\": (true|false).*\"target\": 0.6.*\"test\": \"drop\".*\"unit\": \"-\".*\"value\": 0\\.[0-9]")
add_test(NAME cli_stones_write COMMAND bedtwin stones --out ${CMAKE_BINARY_DIR}/test-out/stones --json)
set_tests_properties(cli_stones_write PROPERTIES FIXTURES_SETUP stones_out PASS_REGULAR_EXPRESSION "\"volume_error\": -0\\.[0-2]")
add_test(NAME paraview_reads_stones COMMAND ${PVPYTHON} ${PROJECT_SOURCE_DIR}/tests/paraview/load_stones.py ${CMAKE_BINARY_DIR}/test-out/stones 30)
set_tests_properties(paraview_reads_stones PROPERTIES FIXTURES_REQUIRED stones_out PASS_REGULAR_EXPRESSION "paraview read 4 stones, 120 spheres")
add_test(NAME cli_calibrate_rejects_unknown_key COMMAND bedtwin calibrate drop --params ${PROJECT_SOURCE_DIR}/tests/data/calibration/unknown-key.json)
set_tests_properties(cli_calibrate_rejects_unknown_key PROPERTIES PASS_REGULAR_EXPRESSION "unknown-key.json.params.colour: unknown key")
# A small bed built end to end by the CLI, reloaded from its checkpoint, opened in ParaView; a
# bed option file with a misspelt key is refused naming it.
add_test(NAME cli_bed_build_mini COMMAND bedtwin bed build --config ${PROJECT_SOURCE_DIR}/tests/data/bed/mini-bed.json --cycles 1 --threads 1 --quiet --out ${CMAKE_BINARY_DIR}/test-out/mini-bed)
set_tests_properties(cli_bed_build_mini PROPERTIES FIXTURES_SETUP mini_bed PASS_REGULAR_EXPRESSION "bed slice: [0-9]+ stones.*void ratio in the control volume.*saved:")
# Stopped by SIGTERM and run again, a build continues from its resume point to the same bed.
add_test(NAME cli_bed_build_resumes COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/bed_resume.sh $<TARGET_FILE:bedtwin>
         ${PROJECT_SOURCE_DIR}/tests/data/bed/mini-bed.json ${CMAKE_BINARY_DIR}/test-out/mini-bed ${CMAKE_BINARY_DIR}/test-out/mini-bed-resumed)
set_tests_properties(cli_bed_build_resumes PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "the same bed")
add_test(NAME cli_bed_stiffen_mini COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli/bed_stiffen.sh $<TARGET_FILE:bedtwin>
         ${CMAKE_BINARY_DIR}/test-out/mini-bed ${CMAKE_BINARY_DIR}/test-out/mini-bed-stiff)
set_tests_properties(cli_bed_stiffen_mini PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "the stiffened bed reloads at its new modulus")
add_test(NAME cli_bed_info_mini COMMAND bedtwin bed info ${CMAKE_BINARY_DIR}/test-out/mini-bed)
set_tests_properties(cli_bed_info_mini PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "reloaded from the checkpoint: [0-9]+ stones")
add_test(NAME paraview_reads_bed COMMAND ${PVPYTHON} ${PROJECT_SOURCE_DIR}/tests/paraview/load_bed.py ${CMAKE_BINARY_DIR}/test-out/mini-bed)
set_tests_properties(paraview_reads_bed PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "paraview read the bed: [0-9]+ spheres")
add_test(NAME cli_bed_run_mini COMMAND bedtwin bed run ${CMAKE_BINARY_DIR}/test-out/mini-bed --program ${PROJECT_SOURCE_DIR}/tests/data/bed/mini-f4.json --threads 1 --quiet --out ${CMAKE_BINARY_DIR}/test-out/mini-bed-run)
set_tests_properties(cli_bed_run_mini PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "sleeper 4: settlement .*point 2 .*point 4 .*series.csv")
add_test(NAME cli_bed_run_refuses_missing_sleeper COMMAND bedtwin bed run ${CMAKE_BINARY_DIR}/test-out/mini-bed --program ${PROJECT_SOURCE_DIR}/tests/data/bed/three-actuators.json --quiet --out ${CMAKE_BINARY_DIR}/test-out/never)
set_tests_properties(cli_bed_run_refuses_missing_sleeper PROPERTIES FIXTURES_REQUIRED mini_bed PASS_REGULAR_EXPRESSION "loading.stages\\[0\\].actuators: actuator F3 acts on sleeper 3, which the slice bed does not have")
# The plan prices what the builder builds: its spheres per stone unless --spheres says otherwise.
add_test(NAME cli_bed_plan_builder_defaults COMMAND bedtwin bed plan --preset slice --json)
set_tests_properties(cli_bed_plan_builder_defaults PROPERTIES PASS_REGULAR_EXPRESSION "\"spheres_per_stone\": 8,.*\"stones\": 14442")
add_test(NAME cli_bed_rejects_unknown_key COMMAND bedtwin bed build --config ${PROJECT_SOURCE_DIR}/tests/data/bed/unknown-key.json --out ${CMAKE_BINARY_DIR}/test-out/never)
set_tests_properties(cli_bed_rejects_unknown_key PROPERTIES PASS_REGULAR_EXPRESSION "unknown-key.json.compaction.cyles: unknown key")
# The shipped calibrated parameters load and still meet the tilt target (the robust one: Coulomb).
add_test(NAME cli_calibrate_tilt_shipped_params COMMAND ${CMAKE_COMMAND} -E env OMP_NUM_THREADS=2 $<TARGET_FILE:bedtwin> calibrate tilt
         --params ${PROJECT_SOURCE_DIR}/examples/materials/ballast-calibrated.json --json)
set_tests_properties(cli_calibrate_tilt_shipped_params PROPERTIES PASS_REGULAR_EXPRESSION "\"pass\": true,.*\"test\": \"tilt\"")
