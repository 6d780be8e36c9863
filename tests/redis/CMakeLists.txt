# Redis queue tests (issue 9): each test starts its own redis-server (Debian) on a free loopback port.
add_executable(test_redis
  RedisServerFixture.cpp
  redis_client_test.cpp
  redis_queue_test.cpp
  redis_render_test.cpp
  redis_tiles_test.cpp)
target_link_libraries(test_redis PRIVATE lucent_redis lucent_catch_main nlohmann_json::nlohmann_json)
catch_discover_tests(test_redis EXTRA_ARGS -w NoTests PROPERTIES TIMEOUT 120)

# End to end with real processes (deploy/cluster.sh, lucentd --role api|worker): needs lucentd.
if(TARGET lucentd)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_FOUND)
    add_test(NAME redis_cluster_e2e
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cluster_e2e_test.py $<TARGET_FILE:lucentd>
                     ${PROJECT_SOURCE_DIR}/deploy ${PROJECT_SOURCE_DIR}/scenes)
    # Serial: it measures the speed-up of splitting a job, which concurrent tests would distort. Under the
    # sanitizers (LUCENT_NO_SPEED_ASSERT) it measures nothing, so it shares the cores like any test there
    # (it took 118 s alone on one of the two cores).
    if(LUCENT_SANITIZE)
      set_tests_properties(redis_cluster_e2e PROPERTIES TIMEOUT 300 COST 120)  # started first: the longest test
    else()
      set_tests_properties(redis_cluster_e2e PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
    endif()
  endif()
endif()

# deploy/compose.yaml's scale-out services and deploy/cluster.sh run the same command lines.
if(EXISTS ${PROJECT_SOURCE_DIR}/deploy/compose.yaml)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_FOUND)
    add_test(NAME deploy_compose_matches_cluster_sh
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/compose_cluster_test.py
                     ${PROJECT_SOURCE_DIR}/deploy)
  endif()
endif()
