# formation-robot: the on-robot app (cameras -> marks -> controller -> motor driver, with
# velocities shared over Cyclone DDS on ROS 2 wire types). Debian 12 packages:
# libyaml-cpp-dev, cyclonedds-dev, cyclonedds-tools (idlc), libopencv-dev, libgtest-dev.
enable_language(C)                     # idlc generates C sources
find_package(yaml-cpp REQUIRED)        # target: plain yaml-cpp (Debian 0.7 has no alias)
find_package(CycloneDDS REQUIRED)      # CycloneDDS::ddsc and idlc_generate()
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(Threads REQUIRED)

# C types for the ROS 2 messages (geometry_msgs::msg::dds_::TwistStamped_ and Twist_).
# NO_TYPE_INFO (idlc -t): the topic descriptors carry no XTypes type information, so the
# robot's endpoints announce none and match peers by type name alone, as ROS 2 does.
# Without it, a peer announcing the same type name with another definition made
# Debian's libddsc 0.10.2 ask for that peer's type and crash on the reply
# (ddsi_tl_handle_reply -> ddsi_xt_type_init_impl); docs/deployment.md, "DDS and
# hostile peers", says which paths remain and what closes them.
idlc_generate(TARGET formation_robot_msgs FILES ${CMAKE_CURRENT_SOURCE_DIR}/idl/RosMsgs.idl
              WARNINGS no-implicit-extensibility NO_TYPE_INFO)

# Motor drivers register themselves: a new driver is one new file in src/drivers/.
file(GLOB FORMATION_ROBOT_DRIVERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/drivers/*.cpp)

# An OBJECT library, not STATIC: the drivers' static registrations must not be dropped by
# the linker, and the unit tests link the very same objects as the binary.
add_library(formation_robot_objs OBJECT
  src/config.cpp
  src/config_section.cpp
  src/driver.cpp
  src/driver_supervisor.cpp
  src/serial_port.cpp
  src/can_bus.cpp
  src/safety.cpp
  src/dds_link.cpp
  src/plan_link.cpp
  src/dds_type_lookup_guard.c
  src/vision.cpp
  src/app.cpp
  src/signals.cpp
  ${FORMATION_ROBOT_DRIVERS}
)
target_include_directories(formation_robot_objs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# The generated C sources are compiled once, here (PRIVATE: an INTERFACE target's sources
# would otherwise be compiled again into every target linking these objects).
target_link_libraries(formation_robot_objs PRIVATE formation_robot_msgs)
target_link_libraries(formation_robot_objs PUBLIC
  formation::core CycloneDDS::ddsc yaml-cpp
  opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio Threads::Threads)
# DDS Security plugins (libdds_security_{auth,ac,crypto}.so): the default of
# communication.security.plugin_dir. Debian keeps them out of the library path.
find_path(FORMATION_DDS_SECURITY_DIR libdds_security_auth.so
          PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/libddsc0debian /usr/lib /usr/local/lib
          PATH_SUFFIXES libddsc0debian NO_DEFAULT_PATH)
if(NOT FORMATION_DDS_SECURITY_DIR)
  set(FORMATION_DDS_SECURITY_DIR "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/libddsc0debian")
endif()
target_compile_definitions(formation_robot_objs PRIVATE
  FORMATION_DDS_SECURITY_DIR="${FORMATION_DDS_SECURITY_DIR}")
target_compile_options(formation_robot_objs PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic>)

# The mark detector lives in the core; until its implementation is part of formation_core
# the app builds without the camera stage (a follower then fails at start, exit 2).
get_target_property(_formation_core_sources formation_core SOURCES)
list(FILTER _formation_core_sources INCLUDE REGEX "detector")
if(_formation_core_sources)
  target_compile_definitions(formation_robot_objs PUBLIC FORMATION_ROBOT_HAS_DETECTOR=1)
else()
  message(WARNING "formation-robot: formation_core has no detector yet; followers cannot run")
endif()

add_executable(formation-robot src/main.cpp)
target_link_libraries(formation-robot PRIVATE formation_robot_objs)
target_compile_definitions(formation-robot PRIVATE FORMATION_VERSION="${PROJECT_VERSION}")
install(TARGETS formation-robot RUNTIME DESTINATION bin)

if(FORMATION_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_executable(formation_robot_tests
    tests/test_config.cpp
    tests/test_framing.cpp
    tests/test_drivers.cpp
    tests/test_safety.cpp
    tests/test_plan_link.cpp
  )
  target_link_libraries(formation_robot_tests PRIVATE formation_robot_objs GTest::gtest_main)
  # The generated message headers only (test_plan_link.cpp fills a Plan_): its C sources
  # are compiled once, into formation_robot_objs.
  target_include_directories(formation_robot_tests PRIVATE
    $<TARGET_PROPERTY:formation_robot_msgs,INTERFACE_INCLUDE_DIRECTORIES>)
  target_compile_definitions(formation_robot_tests PRIVATE
    FORMATION_ROBOT_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/config")
  gtest_discover_tests(formation_robot_tests PROPERTIES LABELS robot DISCOVERY_TIMEOUT 30)
endif()
