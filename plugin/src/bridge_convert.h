// LayerData <-> lmsa_layer (bridge_c_api.h), header-only: each side of the bridge compiles its
// own copy, so every allocation stays in the C++ runtime of the side that made it.
#pragma once
#include <vector>

#include "bridge_c_api.h"
#include "layer_data.h"

namespace lmsa {

// A deep copy of a C layer.
inline LayerData layerFromC(const lmsa_layer& c)
{
	LayerData l;
	l.name = c.name ? c.name : "";
	l.vertices.assign(c.vertices, c.vertices + 3 * c.n_vertices);
	l.faces.assign(c.faces, c.faces + 3 * c.n_faces);
	l.edges.assign(c.edges, c.edges + 2 * c.n_edges);
	for (int32_t a = 0; a < c.n_attributes; ++a)
		l.vertex_attributes.emplace_back(c.attribute_names[a],
				std::vector<double>(c.attribute_values[a], c.attribute_values[a] + c.n_vertices));
	if (c.quality) { l.has_quality = true; l.vertex_quality.assign(c.quality, c.quality + c.n_vertices); }
	if (c.colors) { l.has_colors = true; l.vertex_colors.assign(c.colors, c.colors + 4 * c.n_vertices); }
	if (c.source_path) { l.has_source_path = true; l.source_path = c.source_path; }
	l.replace = c.replace;
	return l;
}

// C views of LayerData (pointers into `source`, which must outlive this object).
struct CLayers {
	std::vector<lmsa_layer> layers;
	std::vector<std::vector<const char*>> names;
	std::vector<std::vector<const double*>> values;

	explicit CLayers(const std::vector<LayerData>& source)
	{
		const std::size_t n = source.size();
		layers.resize(n);
		names.resize(n);
		values.resize(n);
		for (std::size_t i = 0; i < n; ++i) {
			const LayerData& l = source[i];
			lmsa_layer& c = layers[i];
			c.name = l.name.c_str();
			c.vertices = l.vertices.data(); c.n_vertices = (int64_t) l.vertexCount();
			c.faces = l.faces.data(); c.n_faces = (int64_t) (l.faces.size() / 3);
			c.edges = l.edges.data(); c.n_edges = (int64_t) (l.edges.size() / 2);
			for (const auto& a : l.vertex_attributes) {
				names[i].push_back(a.first.c_str());
				values[i].push_back(a.second.data());
			}
			c.n_attributes = (int32_t) l.vertex_attributes.size();
			c.attribute_names = names[i].data();
			c.attribute_values = values[i].data();
			c.quality = l.has_quality ? l.vertex_quality.data() : nullptr;
			c.colors = l.has_colors ? l.vertex_colors.data() : nullptr;
			c.source_path = l.has_source_path ? l.source_path.c_str() : nullptr;
			c.replace = l.replace;
		}
	}
	CLayers(const CLayers&) = delete;
	CLayers& operator=(const CLayers&) = delete;
};

}  // namespace lmsa
