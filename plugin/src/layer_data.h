// Plain data exchanged between the MeshLab side (filter_lmsa.cpp, Qt + vcg) and the Python
// side (python_bridge.cpp, Python.h only). No Qt and no Python types here, so neither
// translation unit has to include the other's headers.
#pragma once
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace lmsa {

// One MeshLab layer as arrays, mirroring lazyrig.meshlab.native's layer dict.
struct LayerData {
	std::string name;
	std::vector<double> vertices;                 // n*3
	std::vector<int32_t> faces;                   // m*3, indices into vertices
	std::vector<int32_t> edges;                   // k*2
	std::vector<std::pair<std::string, std::vector<double>>> vertex_attributes;  // each n
	bool has_quality = false;
	std::vector<double> vertex_quality;           // n
	bool has_colors = false;
	std::vector<double> vertex_colors;            // n*4, 0..1
	bool has_source_path = false;
	std::string source_path;
	int replace = -1;                             // result only: index of the layer replaced

	std::size_t vertexCount() const { return vertices.size() / 3; }
};

// A parameter value in Python terms (the kind decides the Python type).
struct ParamValue {
	enum Kind { Bool, Int, Float, String } kind = String;
	bool b = false;
	long long i = 0;
	double f = 0.0;
	std::string s;
};

struct FilterResult {
	std::vector<LayerData> layers;
	std::string log;
	int current = -1;  // optional: index (after the update) of the layer to make current
};

}  // namespace lmsa
