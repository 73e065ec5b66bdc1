// MeshLab side of libfilter_lmsa.so: filter table, parameters, MeshDocument <-> arrays.
// Python.h is confined to python_bridge.cpp (included there before anything else); this file
// talks to it only through the C interface of bridge_c_api.h.
#include "bridge_convert.h"

#include "filter_lmsa.h"

#include <dlfcn.h>

#include <cmath>
#include <cstdlib>
#include <sstream>

#include <QFile>
#include <QFileInfo>
#include <QJsonArray>
#include <QJsonDocument>
#include <QJsonObject>

#include <vcg/complex/allocate.h>

#include "embedded.h"

#ifndef LMSA_BRIDGE_DLMOPEN
#define LMSA_BRIDGE_DLMOPEN 0
#endif
#ifndef LMSA_BRIDGE_PATH
#define LMSA_BRIDGE_PATH ""
#endif

namespace {

struct Bridge {
	lmsa_bridge_apply_fn apply = nullptr;
	lmsa_bridge_registry_json_fn registryJson = nullptr;
	lmsa_bridge_release_fn release = nullptr;
};

#if LMSA_BRIDGE_DLMOPEN
// Where liblmsa_pybridge.so is: $LAZYRIG_PYBRIDGE, else lmsa/ next to this plugin, else the
// build tree. (Not in plugins/ itself: MeshLab would try to load it as a plugin.)
QString bridgePath()
{
	const QByteArray env = qgetenv("LAZYRIG_PYBRIDGE");
	if (!env.isEmpty())
		return QString::fromLocal8Bit(env);
	Dl_info info;
	if (dladdr(reinterpret_cast<void*>(&bridgePath), &info) && info.dli_fname) {
		const QString near = QFileInfo(QString::fromLocal8Bit(info.dli_fname)).absolutePath() + "/lmsa/liblmsa_pybridge.so";
		if (QFileInfo::exists(near))
			return near;
	}
	return QString(LMSA_BRIDGE_PATH);
}

// The Python bridge in a new link-map namespace (dlmopen): the interpreter, numpy and the
// pymeshlab that lazyrig imports (double-precision libmeshlab-common.so, Qt 5.15.2) cannot
// clash there with this MeshLab's own single-precision libmeshlab-common.so of the same soname.
const Bridge& bridge()
{
	static Bridge b;
	if (b.apply)
		return b;
	const QString path = bridgePath();
	void* h = dlmopen(LM_ID_NEWLM, path.toLocal8Bit().constData(), RTLD_NOW | RTLD_LOCAL);
	if (h == nullptr)
		throw MLException("LMSA: cannot load the Python bridge " + path + ": " + QString::fromLocal8Bit(dlerror()));
	b.apply = reinterpret_cast<lmsa_bridge_apply_fn>(dlsym(h, "lmsa_bridge_apply"));
	b.registryJson = reinterpret_cast<lmsa_bridge_registry_json_fn>(dlsym(h, "lmsa_bridge_registry_json"));
	b.release = reinterpret_cast<lmsa_bridge_release_fn>(dlsym(h, "lmsa_bridge_release"));
	if (!b.apply || !b.registryJson || !b.release) {
		b = Bridge();
		throw MLException("LMSA: " + path + " lacks the lmsa_bridge_* functions");
	}
	return b;
}
#else
// pymeshlab: the bridge is linked in and uses the interpreter already running.
const Bridge& bridge()
{
	static const Bridge b {&lmsa_bridge_apply, &lmsa_bridge_registry_json, &lmsa_bridge_release};
	return b;
}
#endif

// Result of the bridge, released on scope exit (it owns the memory on its side).
class BridgeResult {
public:
	explicit BridgeResult(const lmsa_result* r) : r_(r) {}
	~BridgeResult() { if (r_) bridge().release(r_); }
	BridgeResult(const BridgeResult&) = delete;
	BridgeResult& operator=(const BridgeResult&) = delete;
	const lmsa_result* operator->() const { return r_; }
private:
	const lmsa_result* r_;
};

using Alloc = vcg::tri::Allocator<CMeshO>;

// A float parameter as Python should see it. MeshLab's FloatValue is constructed from a C++
// float (also in double builds), so 0.1 arrives as 0.10000000149: hand Python the shortest
// decimal that round-trips the float instead (0.1), which is what the user typed.
double pythonFloat(Scalarm v)
{
	const float f = (float) v;
	for (int digits = 6; digits < 9; ++digits) {
		const double d = std::strtod(QString::number((double) f, 'g', digits).toUtf8().constData(), nullptr);
		if ((float) d == f)
			return d;
	}
	return (double) f;
}

std::vector<FilterLmsaPlugin::FilterDef> parseTable(const QByteArray& json, QString* digest)
{
	QJsonParseError err;
	QJsonDocument doc = QJsonDocument::fromJson(json, &err);
	if (doc.isNull())
		throw MLException("libfilter_lmsa: embedded filter table is not JSON: " + err.errorString());
	QJsonObject root = doc.object();
	if (digest)
		*digest = root.value("digest").toString();
	std::vector<FilterLmsaPlugin::FilterDef> defs;
	for (const QJsonValue& fv : root.value("filters").toArray()) {
		QJsonObject f = fv.toObject();
		FilterLmsaPlugin::FilterDef d;
		d.name = f.value("name").toString();
		d.displayName = f.value("display_name").toString();
		d.description = f.value("description").toString();
		for (const QJsonValue& pv : f.value("params").toArray()) {
			QJsonObject p = pv.toObject();
			FilterLmsaPlugin::ParamDef pd;
			pd.name = p.value("name").toString();
			pd.kind = p.value("kind").toString();
			pd.label = p.value("label").toString();
			pd.description = p.value("description").toString();
			pd.defaultValue = p.value("default").toVariant();
			for (const QJsonValue& c : p.value("choices").toArray())
				pd.choices << c.toString();
			for (const QJsonValue& e : p.value("extensions").toArray())
				pd.extensions << e.toString();
			d.params.push_back(pd);
		}
		defs.push_back(d);
	}
	return defs;
}

// Non-deleted vertices of a mesh, in the order they are handed to Python.
std::vector<CVertexO*> liveVertices(CMeshO& cm)
{
	std::vector<CVertexO*> out;
	out.reserve(cm.vn);
	for (CVertexO& v : cm.vert)
		if (!v.IsD())
			out.push_back(&v);
	return out;
}

// A MeshModel as arrays (compacted: deleted elements are skipped).
lmsa::LayerData toLayer(MeshModel& mm)
{
	CMeshO& cm = mm.cm;
	lmsa::LayerData l;
	l.name = mm.label().toStdString();
	if (!mm.fullName().isEmpty()) {
		l.has_source_path = true;
		l.source_path = mm.fullName().toStdString();
	}
	std::vector<CVertexO*> verts = liveVertices(cm);
	std::vector<int32_t> remap(cm.vert.size(), -1);
	l.vertices.reserve(verts.size() * 3);
	for (std::size_t i = 0; i < verts.size(); ++i) {
		remap[vcg::tri::Index(cm, verts[i])] = (int32_t) i;
		for (int k = 0; k < 3; ++k)
			l.vertices.push_back((double) verts[i]->P()[k]);
	}
	for (CFaceO& f : cm.face) {
		if (f.IsD()) continue;
		for (int k = 0; k < 3; ++k)
			l.faces.push_back(remap[vcg::tri::Index(cm, f.V(k))]);
	}
	for (CEdgeO& e : cm.edge) {
		if (e.IsD()) continue;
		for (int k = 0; k < 2; ++k)
			l.edges.push_back(remap[vcg::tri::Index(cm, e.V(k))]);
	}
	std::vector<std::string> names;
	Alloc::GetAllPerVertexAttribute<Scalarm>(cm, names);
	for (const std::string& name : names) {
		auto h = Alloc::FindPerVertexAttribute<Scalarm>(cm, name);
		if (!Alloc::IsValidHandle<Scalarm>(cm, h)) continue;
		std::vector<double> values;
		values.reserve(verts.size());
		for (CVertexO* v : verts)
			values.push_back((double) h[v]);
		l.vertex_attributes.emplace_back(name, std::move(values));
	}
	if (mm.hasDataMask(MeshModel::MM_VERTQUALITY)) {
		l.has_quality = true;
		for (CVertexO* v : verts)
			l.vertex_quality.push_back((double) v->Q());
	}
	if (mm.hasDataMask(MeshModel::MM_VERTCOLOR)) {
		l.has_colors = true;
		for (CVertexO* v : verts)
			for (int k = 0; k < 4; ++k)
				l.vertex_colors.push_back(v->C()[k] / 255.0);
	}
	return l;
}

// Per-vertex data (attributes, quality, colour) of a result layer onto the given vertices.
void writeVertexData(MeshModel& mm, const std::vector<CVertexO*>& verts, const lmsa::LayerData& l)
{
	CMeshO& cm = mm.cm;
	for (const auto& a : l.vertex_attributes) {
		auto h = Alloc::GetPerVertexAttribute<Scalarm>(cm, a.first);
		for (std::size_t i = 0; i < verts.size(); ++i)
			h[verts[i]] = (Scalarm) a.second[i];
	}
	if (l.has_quality) {
		mm.updateDataMask(MeshModel::MM_VERTQUALITY);
		for (std::size_t i = 0; i < verts.size(); ++i)
			verts[i]->Q() = (Scalarm) l.vertex_quality[i];
	}
	if (l.has_colors) {
		mm.updateDataMask(MeshModel::MM_VERTCOLOR);
		for (std::size_t i = 0; i < verts.size(); ++i)
			for (int k = 0; k < 4; ++k)
				verts[i]->C()[k] = (unsigned char) std::lround(l.vertex_colors[4 * i + k] * 255.0);
	}
}

// Replace the whole geometry of mm by the result layer.
void writeGeometry(MeshModel& mm, const lmsa::LayerData& l)
{
	CMeshO& cm = mm.cm;
	cm.Clear();
	const std::size_t n = l.vertexCount();
	const std::size_t nf = l.faces.size() / 3, ne = l.edges.size() / 2;
	if (n) Alloc::AddVertices(cm, n);
	for (std::size_t i = 0; i < n; ++i)
		cm.vert[i].P() = Point3m((Scalarm) l.vertices[3 * i], (Scalarm) l.vertices[3 * i + 1], (Scalarm) l.vertices[3 * i + 2]);
	if (nf) Alloc::AddFaces(cm, nf);
	for (std::size_t j = 0; j < nf; ++j)
		for (int k = 0; k < 3; ++k)
			cm.face[j].V(k) = &cm.vert[l.faces[3 * j + k]];
	if (ne) Alloc::AddEdges(cm, ne);
	for (std::size_t j = 0; j < ne; ++j)
		for (int k = 0; k < 2; ++k)
			cm.edge[j].V(k) = &cm.vert[l.edges[2 * j + k]];
	writeVertexData(mm, liveVertices(cm), l);
	mm.updateBoxAndNormals();
}

void checkIndices(const lmsa::LayerData& l)
{
	const int32_t n = (int32_t) l.vertexCount();
	for (int32_t i : l.faces)
		if (i < 0 || i >= n) throw MLException("libfilter_lmsa: face index out of range in result layer " + QString::fromStdString(l.name));
	for (int32_t i : l.edges)
		if (i < 0 || i >= n) throw MLException("libfilter_lmsa: edge index out of range in result layer " + QString::fromStdString(l.name));
	const std::size_t nv = l.vertexCount();
	for (const auto& a : l.vertex_attributes)
		if (a.second.size() != nv) throw MLException("libfilter_lmsa: attribute size mismatch in " + QString::fromStdString(a.first));
	if (l.has_quality && l.vertex_quality.size() != nv) throw MLException("libfilter_lmsa: quality size mismatch");
	if (l.has_colors && l.vertex_colors.size() != 4 * nv) throw MLException("libfilter_lmsa: colour size mismatch");
}

// With LMSA_TRACE_FILE set, append one JSON line per applied filter describing the
// MeshDocument afterwards (read back from MeshLab's own data): lets a GUI test check the
// result layers of a filter it triggered through the menus.
void writeTrace(const FilterLmsaPlugin::FilterDef& d,
		const std::vector<std::pair<std::string, lmsa::ParamValue>>& params, MeshDocument& md)
{
	const QByteArray path = qgetenv("LMSA_TRACE_FILE");
	if (path.isEmpty())
		return;
	QJsonObject p;
	for (const auto& kv : params) {
		const lmsa::ParamValue& v = kv.second;
		const QString key = QString::fromStdString(kv.first);
		switch (v.kind) {
		case lmsa::ParamValue::Bool: p[key] = v.b; break;
		case lmsa::ParamValue::Int: p[key] = (qint64) v.i; break;
		case lmsa::ParamValue::Float: p[key] = v.f; break;
		default: p[key] = QString::fromStdString(v.s); break;
		}
	}
	QJsonArray layers;
	int current = -1, index = 0;
	for (MeshModel& m : md.meshIterator()) {
		if (&m == md.mm()) current = index;
		++index;
		std::vector<std::string> names;
		Alloc::GetAllPerVertexAttribute<Scalarm>(m.cm, names);
		QJsonArray attrs;
		for (const std::string& n : names) attrs.append(QString::fromStdString(n));
		QJsonObject l;
		l["name"] = m.label();
		l["vertices"] = m.cm.vn;
		l["faces"] = m.cm.fn;
		l["edges"] = m.cm.en;
		l["attributes"] = attrs;
		l["has_quality"] = m.hasDataMask(MeshModel::MM_VERTQUALITY);
		l["has_colors"] = m.hasDataMask(MeshModel::MM_VERTCOLOR);
		QJsonArray first;
		for (CVertexO& v : m.cm.vert) {
			if (v.IsD()) continue;
			first.append(QJsonArray{(double) v.P()[0], (double) v.P()[1], (double) v.P()[2]});
			if (first.size() >= 3) break;
		}
		l["first_vertices"] = first;
		layers.append(l);
	}
	QJsonObject o;
	o["filter"] = d.name;
	o["display_name"] = d.displayName;
	o["params"] = p;
	o["layers"] = layers;
	o["current"] = current;
	o["scalar_bytes"] = (int) sizeof(Scalarm);
	QFile f(QString::fromLocal8Bit(path));
	if (f.open(QIODevice::Append | QIODevice::Text))
		f.write(QJsonDocument(o).toJson(QJsonDocument::Compact) + "\n");
}

}  // namespace

FilterLmsaPlugin::FilterLmsaPlugin()
{
	defs = parseTable(QByteArray(lmsa::kFilterTableJson), &tableDigest);
	for (std::size_t i = 0; i < defs.size(); ++i)
		typeList.push_back((ActionIDType) i);
	for (ActionIDType id : types())
		actionList.push_back(new QAction(filterName(id), this));
}

QString FilterLmsaPlugin::pluginName() const
{
	return "FilterLMSA";
}

QString FilterLmsaPlugin::vendor() const
{
	return "lazyrig";
}

const FilterLmsaPlugin::FilterDef& FilterLmsaPlugin::def(ActionIDType id) const
{
	if (id < 0 || (std::size_t) id >= defs.size())
		throw MLException("libfilter_lmsa: unknown filter id " + QString::number(id));
	return defs[(std::size_t) id];
}

QString FilterLmsaPlugin::filterName(ActionIDType id) const
{
	return def(id).displayName;
}

QString FilterLmsaPlugin::pythonFilterName(ActionIDType id) const
{
	return def(id).name;
}

QString FilterLmsaPlugin::filterInfo(ActionIDType id) const
{
	const FilterDef& d = def(id);
	QString info = d.description.toHtmlEscaped();
	info += "<br><br>Runs <code>lazyrig</code>'s <code>" + d.name + "</code> (LMSA: Hu, Liang and Zhao, "
			"<i>Journal of Software</i> 17(10), 2006).";
	return info;
}

FilterPlugin::FilterClass FilterLmsaPlugin::getClass(const QAction*) const
{
	return FilterPlugin::Other;
}

FilterPlugin::FilterArity FilterLmsaPlugin::filterArity(const QAction*) const
{
	return SINGLE_MESH;
}

int FilterLmsaPlugin::getPreConditions(const QAction*) const
{
	return MeshModel::MM_NONE;
}

int FilterLmsaPlugin::postCondition(const QAction*) const
{
	return MeshModel::MM_VERTCOORD | MeshModel::MM_VERTNORMAL | MeshModel::MM_VERTCOLOR |
			MeshModel::MM_VERTQUALITY | MeshModel::MM_FACENUMBER | MeshModel::MM_VERTNUMBER;
}

RichParameterList FilterLmsaPlugin::initParameterList(const QAction* a, const MeshModel&)
{
	RichParameterList list;
	for (const ParamDef& p : def(ID(a)).params) {
		const QString label = p.label.isEmpty() ? p.name : p.label;
		if (p.kind == "bool")
			list.addParam(RichBool(p.name, p.defaultValue.toBool(), label, p.description));
		else if (p.kind == "int")
			list.addParam(RichInt(p.name, p.defaultValue.toInt(), label, p.description));
		else if (p.kind == "float")
			list.addParam(RichFloat(p.name, (Scalarm) p.defaultValue.toDouble(), label, p.description));
		else if (p.kind == "enum")
			list.addParam(RichEnum(p.name, std::max(0, p.choices.indexOf(p.defaultValue.toString())),
					p.choices, label, p.description));
		else if (p.kind == "file_open") {
			QStringList exts;
			for (const QString& e : p.extensions) exts << "*." + e;
			if (exts.isEmpty()) exts << "*";
			list.addParam(RichFileOpen(p.name, p.defaultValue.toString(), exts, label, p.description));
		}
		else if (p.kind == "file_save")
			list.addParam(RichFileSave(p.name, p.defaultValue.toString(),
					p.extensions.isEmpty() ? QString("*") : "*." + p.extensions.first(), label, p.description));
		else
			list.addParam(RichString(p.name, p.defaultValue.toString(), label, p.description));
	}
	return list;
}

void FilterLmsaPlugin::checkRegistryOnce()
{
	if (registryChecked)
		return;
	registryChecked = true;
	std::string json, error;
	try {
		BridgeResult r(bridge().registryJson());
		if (r->ok) json = r->text; else error = r->error ? r->error : "?";
	}
	catch (const MLException& e) {
		error = e.what();
	}
	if (json.empty()) {
		log(GLLogStream::WARNING, "LMSA: cannot read the lazyrig filter registry: %s", error.c_str());
		return;
	}
	QString digest;
	parseTable(QByteArray::fromStdString(json), &digest);
	if (digest != tableDigest)
		log(GLLogStream::WARNING,
			"LMSA: this libfilter_lmsa.so was built against a different lazyrig filter registry; "
			"parameters may differ. Rebuild it with plugin/build.sh.");
}

std::map<std::string, QVariant> FilterLmsaPlugin::applyFilter(
		const QAction* action,
		const RichParameterList& par,
		MeshDocument& md,
		unsigned int& /*postConditionMask*/,
		vcg::CallBackPos* cb)
{
	const FilterDef& d = def(ID(action));
	if (cb) cb(0, qUtf8Printable(d.displayName));
	checkRegistryOnce();

	// Layers in document order; remember each one's live vertices for in-place updates.
	std::vector<MeshModel*> models;
	std::vector<lmsa::LayerData> layers;
	int current = -1;
	for (MeshModel& m : md.meshIterator()) {
		if (&m == md.mm()) current = (int) models.size();
		models.push_back(&m);
		layers.push_back(toLayer(m));
	}

	std::vector<std::pair<std::string, lmsa::ParamValue>> params;
	for (const ParamDef& p : d.params) {
		lmsa::ParamValue v;
		const QString& n = p.name;
		if (p.kind == "bool") { v.kind = lmsa::ParamValue::Bool; v.b = par.getBool(n); }
		else if (p.kind == "int") { v.kind = lmsa::ParamValue::Int; v.i = par.getInt(n); }
		else if (p.kind == "float") { v.kind = lmsa::ParamValue::Float; v.f = pythonFloat(par.getFloat(n)); }
		else if (p.kind == "enum") {
			const int idx = par.getEnum(n);
			if (idx < 0 || idx >= p.choices.size())
				throw MLException(QString("LMSA: parameter %1: choice %2 out of range").arg(n).arg(idx));
			v.s = p.choices[idx].toStdString();
		}
		else if (p.kind == "file_open") v.s = par.getOpenFileName(n).toStdString();
		else if (p.kind == "file_save") v.s = par.getSaveFileName(n).toStdString();
		else v.s = par.getString(n).toStdString();
		params.emplace_back(n.toStdString(), v);
	}

	lmsa::FilterResult result;
	{
		std::vector<lmsa_param> cparams;
		for (const auto& p : params) {
			lmsa_param c {};
			c.name = p.first.c_str();
			switch (p.second.kind) {
			case lmsa::ParamValue::Bool: c.kind = LMSA_PARAM_BOOL; c.i = p.second.b ? 1 : 0; break;
			case lmsa::ParamValue::Int: c.kind = LMSA_PARAM_INT; c.i = p.second.i; break;
			case lmsa::ParamValue::Float: c.kind = LMSA_PARAM_FLOAT; c.f = p.second.f; break;
			default: c.kind = LMSA_PARAM_STRING; c.s = p.second.s.c_str(); break;
			}
			cparams.push_back(c);
		}
		lmsa::CLayers clayers(layers);
		const std::string filterName = d.name.toStdString();
		BridgeResult r(bridge().apply(filterName.c_str(), clayers.layers.data(), (int32_t) clayers.layers.size(),
				current, cparams.data(), (int32_t) cparams.size()));
		if (!r->ok)
			throw MLException(QString("LMSA: %1 failed: %2").arg(d.name, QString::fromUtf8(r->error)));
		result.log = r->log ? r->log : "";
		result.current = r->current;
		for (int32_t i = 0; i < r->n_layers; ++i)
			result.layers.push_back(lmsa::layerFromC(r->layers[i]));
	}
	for (const lmsa::LayerData& l : result.layers)
		checkIndices(l);

	for (const lmsa::LayerData& l : result.layers) {
		if (l.replace >= 0) {
			MeshModel& mm = *models.at((std::size_t) l.replace);
			const lmsa::LayerData& before = layers[(std::size_t) l.replace];
			const bool sameTopology = before.vertexCount() == l.vertexCount() &&
					before.faces == l.faces && before.edges == l.edges;
			if (sameTopology) {
				std::vector<CVertexO*> verts = liveVertices(mm.cm);
				bool moved = false;
				for (std::size_t i = 0; i < verts.size(); ++i)
					for (int k = 0; k < 3; ++k) {
						Scalarm c = (Scalarm) l.vertices[3 * i + k];
						if (verts[i]->P()[k] != c) { verts[i]->P()[k] = c; moved = true; }
					}
				writeVertexData(mm, verts, l);
				if (moved) mm.updateBoxAndNormals();
			}
			else {
				writeGeometry(mm, l);
			}
			if (!l.name.empty()) mm.setLabel(QString::fromStdString(l.name));
		}
		else {
			MeshModel* mm = md.addNewMesh(
					l.has_source_path ? QString::fromStdString(l.source_path) : QString(),
					QString::fromStdString(l.name), false);
			writeGeometry(*mm, l);
			models.push_back(mm);
		}
	}
	// lazyrig's filters never change the current layer (new layers are added behind it),
	// unless a result names one.
	if (result.current >= 0 && (std::size_t) result.current < models.size())
		md.setCurrentMesh(models[(std::size_t) result.current]->id());

	writeTrace(d, params, md);

	std::istringstream lines(result.log);
	std::string line;
	while (std::getline(lines, line))
		if (!line.empty()) log("%s", line.c_str());
	if (cb) cb(100, qUtf8Printable(d.displayName));
	// pymeshlab returns this map from MeshSet.apply_filter: the log as {"log": str}.
	std::map<std::string, QVariant> outputs;
	outputs["log"] = QVariant(QString::fromStdString(result.log));
	return outputs;
}

MESHLAB_PLUGIN_NAME_EXPORTER(FilterLmsaPlugin)
