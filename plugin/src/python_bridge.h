// Calls into the lazyrig Python package from the MeshLab plugin.
// Inside pymeshlab the interpreter already runs; inside the MeshLab GUI one is started on the
// first call (libpython promoted to RTLD_GLOBAL so numpy's extension modules resolve).
#pragma once
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "layer_data.h"

namespace lmsa {

// Raised with a readable message (Python traceback included) when the Python side fails.
class PythonError : public std::runtime_error {
public:
	using std::runtime_error::runtime_error;
};

// Name of the Python module whose apply_on_arrays() does the work
// (LAZYRIG_NATIVE_MODULE, default lazyrig.meshlab.native).
std::string nativeModuleName();

// Runs module.apply_on_arrays(filter, layers, current, params) and converts the result.
FilterResult applyOnArrays(
		const std::string& filterName,
		const std::vector<LayerData>& layers,
		int current,
		const std::vector<std::pair<std::string, ParamValue>>& params);

// The Python registry's filter table as JSON (same schema as gen_filter_table.py), used to
// warn when the plugin was built against a different registry. Empty on failure.
std::string registryTableJson(std::string* error);

}  // namespace lmsa
