// EDS files of the emulated drives: a DeviceEmulator on memory buses that never runs, so each
// node's values are its power-on ones, written through drive_eds().
#include "teleop/sim/eds_export.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <memory>

#include "teleop/drivers/memory_bus.hpp"
#include "teleop/error.hpp"
#include "teleop/sim/object_dictionary.hpp"
#include "teleop/sim/output_directory.hpp"

namespace teleop::sim {

std::vector<EdsExport> drive_eds_files(const EmulatorSetup& setup) {
  std::vector<std::unique_ptr<drivers::MemoryBus>> memory;
  std::vector<drivers::CanBus*> buses;
  for (const std::string& name : setup.buses) {
    memory.push_back(std::make_unique<drivers::MemoryBus>());
    drivers::MemoryEndpointOptions options;
    options.name = name;
    buses.push_back(&memory.back()->add_endpoint(options));
  }
  const DeviceEmulator emulator(setup, buses);
  const auto shared_id = [&](const EmulatedAxis& axis) {
    int count = 0;
    for (const auto* side : {&setup.master, &setup.slave}) {
      for (const EmulatedAxis& other : *side) count += other.node == axis.node ? 1 : 0;
    }
    return count > 1;
  };
  std::vector<EdsExport> files;
  for (int side = 0; side < 2; ++side) {
    const std::vector<EmulatedAxis>& axes = side == 0 ? setup.master : setup.slave;
    for (std::size_t j = 0; j < axes.size(); ++j) {
      const EmulatedAxis& axis = axes[j];
      const DriveNode& node = side == 0 ? const_cast<DeviceEmulator&>(emulator).master_drive(static_cast<int>(j))
                                        : const_cast<DeviceEmulator&>(emulator).slave_drive(static_cast<int>(j));
      EdsExport file;
      file.file_name = (shared_id(axis) ? axis.bus + "-" : std::string()) + "node-" + std::to_string(axis.node) + ".eds";
      file.label = std::string(side == 0 ? "master" : "slave") + " axis " + std::to_string(j) + " (node " +
                   std::to_string(axis.node) + ")";
      drivers::canopen::EdsFile eds = drive_eds(node);
      eds.file_info.file_name = file.file_name;
      file.text = drivers::canopen::write_eds(eds);
      files.push_back(std::move(file));
    }
  }
  return files;
}

std::vector<std::string> write_drive_eds_files(const EmulatorSetup& setup, const std::string& dir) {
  std::vector<std::string> paths;
  make_output_directory(dir, "--write-eds");
  for (const EdsExport& file : drive_eds_files(setup)) {
    const std::string path = dir + "/" + file.file_name;
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << file.text;
    out.close();
    if (!out) throw Error(ErrorKind::system, path + ": cannot write the EDS file: " + std::strerror(errno));
    paths.push_back(path);
  }
  return paths;
}

}  // namespace teleop::sim
