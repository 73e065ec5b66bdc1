// Python side of libfilter_lmsa.so. Python.h comes first and no Qt header is included in
// this translation unit (Qt's `slots` macro breaks Python's object.h).
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <pthread.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <sstream>

#include "bridge_c_api.h"
#include "bridge_convert.h"
#include "embedded.h"
#include "python_bridge.h"

#ifndef LMSA_EMBED_PYTHON
#define LMSA_EMBED_PYTHON 0
#endif
#ifndef LMSA_BRIDGE_ISOLATED
#define LMSA_BRIDGE_ISOLATED 0
#endif

namespace lmsa {
namespace {

// pthread keys kept free for the host (MeshLab) namespace; see ensureInterpreter().
constexpr int kReservedPthreadKeys = 384;

// Owned reference; releases on scope exit.
class Ref {
public:
	explicit Ref(PyObject* p = nullptr) : p_(p) {}
	~Ref() { Py_XDECREF(p_); }
	Ref(const Ref&) = delete;
	Ref& operator=(const Ref&) = delete;
	PyObject* get() const { return p_; }
	PyObject* release() { PyObject* p = p_; p_ = nullptr; return p; }
	explicit operator bool() const { return p_ != nullptr; }
private:
	PyObject* p_;
};

class GilLock {
public:
	GilLock() : state_(PyGILState_Ensure()) {}
	~GilLock() { PyGILState_Release(state_); }
private:
	PyGILState_STATE state_;
};

// The pending Python exception as text (with traceback); clears it.
std::string takePythonError()
{
	PyObject *type = nullptr, *value = nullptr, *tb = nullptr;
	PyErr_Fetch(&type, &value, &tb);
	if (type == nullptr)
		return "unknown Python error";
	PyErr_NormalizeException(&type, &value, &tb);
	Ref t(type), v(value), b(tb);
	std::string text;
	Ref tbmod(PyImport_ImportModule("traceback"));
	if (tbmod) {
		Ref lines(PyObject_CallMethod(tbmod.get(), "format_exception", "OOO",
				type, value ? value : Py_None, tb ? tb : Py_None));
		if (lines) {
			Ref sep(PyUnicode_FromString(""));
			Ref joined(PyUnicode_Join(sep.get(), lines.get()));
			if (joined) {
				const char* s = PyUnicode_AsUTF8(joined.get());
				if (s) text = s;
			}
		}
	}
	if (text.empty() && value) {
		Ref s(PyObject_Str(value));
		if (s && PyUnicode_AsUTF8(s.get()))
			text = PyUnicode_AsUTF8(s.get());
	}
	PyErr_Clear();
	return text.empty() ? std::string("Python error") : text;
}

[[noreturn]] void throwPython(const std::string& context)
{
	throw PythonError(context + ":\n" + takePythonError());
}

std::string envOr(const char* name, const char* fallback)
{
	const char* v = std::getenv(name);
	return (v && *v) ? std::string(v) : std::string(fallback ? fallback : "");
}

// Starts an interpreter when none runs (MeshLab GUI). Called without the GIL.
void ensureInterpreter()
{
	if (Py_IsInitialized())
		return;
#if LMSA_EMBED_PYTHON
#if !LMSA_BRIDGE_ISOLATED
	// Extension modules (numpy, scipy) expect the Python C API in the global namespace,
	// but MeshLab dlopens plugins RTLD_LOCAL: promote our libpython to RTLD_GLOBAL.
	// (Not needed when the bridge is the root of its own dlmopen namespace: libpython is then
	// one of its dependencies, which that namespace searches for every later dlopen.)
	const std::string libpython = envOr("LAZYRIG_LIBPYTHON", LMSA_LIBPYTHON);
	if (dlopen(libpython.c_str(), RTLD_NOW | RTLD_GLOBAL) == nullptr) {
		const char* err = dlerror();
		throw PythonError("cannot load " + libpython + " with RTLD_GLOBAL: " + (err ? err : "?"));
	}
#endif
#if LMSA_BRIDGE_ISOLATED
	// In a dlmopen namespace this bridge has its own copy of libc, whose pthread key table
	// starts at key 0 again, while every thread's key->value slots are shared with MeshLab's
	// libc: Python's PyGILState key (and pybind11's, numpy's...) would alias keys Qt/glib/Mesa
	// already use, and PyGILState_Ensure would read their values. Allocate (and never use) the
	// low keys in our table first, so every key this namespace creates lies far above MeshLab's.
	for (int i = 0; i < kReservedPthreadKeys; ++i) {
		pthread_key_t unused;
		if (pthread_key_create(&unused, nullptr) != 0)
			break;
	}
#endif
	// program_name = the venv's python: Python's getpath then finds pyvenv.cfg, the base
	// installation's stdlib and the venv's site-packages (where lazyrig is installed).
	const std::string python = envOr("LAZYRIG_PYTHON", LMSA_DEFAULT_PYTHON);
	PyConfig config;
	PyConfig_InitPythonConfig(&config);
	config.install_signal_handlers = 0;  // as Py_InitializeEx(0): leave MeshLab's signals alone
	config.parse_argv = 0;
	PyStatus status = PyConfig_SetBytesString(&config, &config.program_name, python.c_str());
	if (!PyStatus_Exception(status))
		status = Py_InitializeFromConfig(&config);
	PyConfig_Clear(&config);
	if (PyStatus_Exception(status))
		throw PythonError(std::string("cannot start Python (program ") + python + "): " +
				(status.err_msg ? status.err_msg : "?"));
	// Extra import paths, e.g. a source checkout: LAZYRIG_PYTHONPATH=/path/a:/path/b
	const std::string extra = envOr("LAZYRIG_PYTHONPATH", "");
	if (!extra.empty()) {
		PyObject* sysPath = PySys_GetObject("path");  // borrowed
		std::stringstream ss(extra);
		std::string item;
		Py_ssize_t pos = 0;
		while (std::getline(ss, item, ':')) {
			if (item.empty()) continue;
			Ref s(PyUnicode_FromString(item.c_str()));
			PyList_Insert(sysPath, pos++, s.get());
		}
	}
	PyEval_SaveThread();  // release the GIL; every call below takes it with PyGILState_Ensure
#else
	throw PythonError(
		"no Python interpreter is running: this is the pymeshlab build of libfilter_lmsa.so; "
		"load it with pymeshlab.load_plugin(), or use the meshlab-gui build in MeshLab");
#endif
}

// The embedded shim module (src/lmsa_shim.py), created once. Needs the GIL.
PyObject* shim()
{
	static PyObject* module = nullptr;
	if (module)
		return module;
	Ref code(Py_CompileString(kShimSource, "<libfilter_lmsa:lmsa_shim.py>", Py_file_input));
	if (!code)
		throwPython("cannot compile the embedded shim");
	Ref mod(PyImport_ExecCodeModule("_lmsa_plugin_shim", code.get()));
	if (!mod)
		throwPython("cannot initialise the embedded shim");
	module = mod.release();
	return module;
}

PyObject* bytesOf(const void* data, std::size_t nbytes)
{
	return PyBytes_FromStringAndSize(static_cast<const char*>(data), (Py_ssize_t)nbytes);
}

void setItem(PyObject* dict, const char* key, PyObject* value)
{
	if (value == nullptr)
		throwPython(std::string("cannot build ") + key);
	PyDict_SetItemString(dict, key, value);
	Py_DECREF(value);
}

PyObject* layerToPython(const LayerData& l)
{
	Ref d(PyDict_New());
	setItem(d.get(), "name", PyUnicode_FromString(l.name.c_str()));
	setItem(d.get(), "vertices", bytesOf(l.vertices.data(), l.vertices.size() * sizeof(double)));
	setItem(d.get(), "faces", bytesOf(l.faces.data(), l.faces.size() * sizeof(int32_t)));
	setItem(d.get(), "edges", bytesOf(l.edges.data(), l.edges.size() * sizeof(int32_t)));
	Ref attrs(PyList_New(0));
	for (const auto& a : l.vertex_attributes) {
		Ref pair(Py_BuildValue("(sN)", a.first.c_str(),
				bytesOf(a.second.data(), a.second.size() * sizeof(double))));
		if (!pair) throwPython("cannot build vertex attribute " + a.first);
		PyList_Append(attrs.get(), pair.get());
	}
	PyDict_SetItemString(d.get(), "vertex_attributes", attrs.get());
	if (l.has_quality)
		setItem(d.get(), "vertex_quality", bytesOf(l.vertex_quality.data(), l.vertex_quality.size() * sizeof(double)));
	else
		PyDict_SetItemString(d.get(), "vertex_quality", Py_None);
	if (l.has_colors)
		setItem(d.get(), "vertex_colors", bytesOf(l.vertex_colors.data(), l.vertex_colors.size() * sizeof(double)));
	else
		PyDict_SetItemString(d.get(), "vertex_colors", Py_None);
	if (l.has_source_path)
		setItem(d.get(), "source_path", PyUnicode_FromString(l.source_path.c_str()));
	else
		PyDict_SetItemString(d.get(), "source_path", Py_None);
	return d.release();
}

PyObject* paramToPython(const ParamValue& v)
{
	switch (v.kind) {
	case ParamValue::Bool: return PyBool_FromLong(v.b ? 1 : 0);
	case ParamValue::Int: return PyLong_FromLongLong(v.i);
	case ParamValue::Float: return PyFloat_FromDouble(v.f);
	case ParamValue::String: default: return PyUnicode_FromString(v.s.c_str());
	}
}

// Borrowed item of a result dict; throws when missing.
PyObject* need(PyObject* dict, const char* key)
{
	PyObject* v = PyDict_GetItemString(dict, key);
	if (v == nullptr)
		throw PythonError(std::string("shim result lacks '") + key + "'");
	return v;
}

template <typename T>
std::vector<T> vectorFromBytes(PyObject* bytes, const char* what)
{
	char* buf = nullptr;
	Py_ssize_t len = 0;
	if (PyBytes_AsStringAndSize(bytes, &buf, &len) != 0)
		throwPython(std::string("result field ") + what + " is not bytes");
	if (len % (Py_ssize_t)sizeof(T) != 0)
		throw PythonError(std::string("result field ") + what + " has a partial element");
	std::vector<T> out((std::size_t)len / sizeof(T));
	if (len) std::memcpy(out.data(), buf, (std::size_t)len);
	return out;
}

std::string stringOf(PyObject* s)
{
	const char* c = PyUnicode_AsUTF8(s);
	if (c == nullptr) throwPython("result string is not text");
	return c;
}

LayerData layerFromPython(PyObject* d)
{
	LayerData l;
	l.name = stringOf(need(d, "name"));
	l.vertices = vectorFromBytes<double>(need(d, "vertices"), "vertices");
	l.faces = vectorFromBytes<int32_t>(need(d, "faces"), "faces");
	l.edges = vectorFromBytes<int32_t>(need(d, "edges"), "edges");
	PyObject* attrs = need(d, "vertex_attributes");
	for (Py_ssize_t i = 0; i < PyList_Size(attrs); ++i) {
		PyObject* pair = PyList_GetItem(attrs, i);
		l.vertex_attributes.emplace_back(stringOf(PyTuple_GetItem(pair, 0)),
				vectorFromBytes<double>(PyTuple_GetItem(pair, 1), "vertex attribute"));
	}
	PyObject* q = need(d, "vertex_quality");
	if (q != Py_None) { l.has_quality = true; l.vertex_quality = vectorFromBytes<double>(q, "vertex_quality"); }
	PyObject* c = need(d, "vertex_colors");
	if (c != Py_None) { l.has_colors = true; l.vertex_colors = vectorFromBytes<double>(c, "vertex_colors"); }
	PyObject* s = need(d, "source_path");
	if (s != Py_None) { l.has_source_path = true; l.source_path = stringOf(s); }
	PyObject* r = need(d, "replace");
	l.replace = (r == Py_None) ? -1 : (int)PyLong_AsLong(r);
	return l;
}

}  // namespace

std::string nativeModuleName()
{
	return envOr("LAZYRIG_NATIVE_MODULE", "lazyrig.meshlab.native");
}

FilterResult applyOnArrays(
		const std::string& filterName,
		const std::vector<LayerData>& layers,
		int current,
		const std::vector<std::pair<std::string, ParamValue>>& params)
{
	ensureInterpreter();
	GilLock gil;
	PyObject* mod = shim();
	Ref pyLayers(PyList_New(0));
	for (const LayerData& l : layers) {
		Ref d(layerToPython(l));
		PyList_Append(pyLayers.get(), d.get());
	}
	Ref pyParams(PyDict_New());
	for (const auto& p : params)
		setItem(pyParams.get(), p.first.c_str(), paramToPython(p.second));
	Ref result(PyObject_CallMethod(mod, "apply", "ssOiO",
			nativeModuleName().c_str(), filterName.c_str(), pyLayers.get(), current, pyParams.get()));
	if (!result)
		throwPython("lazyrig filter " + filterName + " failed");
	FilterResult out;
	out.log = stringOf(need(result.get(), "log"));
	PyObject* cur = need(result.get(), "current");
	out.current = (cur == Py_None) ? -1 : (int)PyLong_AsLong(cur);
	PyObject* resLayers = need(result.get(), "layers");
	for (Py_ssize_t i = 0; i < PyList_Size(resLayers); ++i)
		out.layers.push_back(layerFromPython(PyList_GetItem(resLayers, i)));
	return out;
}

std::string registryTableJson(std::string* error)
{
	try {
		ensureInterpreter();
		GilLock gil;
		Ref r(PyObject_CallMethod(shim(), "registry_table_json", nullptr));
		if (!r)
			throwPython("cannot read the lazyrig registry");
		return stringOf(r.get());
	}
	catch (const std::exception& e) {
		if (error) *error = e.what();
		return std::string();
	}
}

}  // namespace lmsa

// ---- C interface (bridge_c_api.h) ------------------------------------------------------------

namespace {

struct ResultHolder {
	lmsa_result r {};
	std::string error, log, text;
	lmsa::FilterResult result;
	std::unique_ptr<lmsa::CLayers> layers;
};

}  // namespace

extern "C" __attribute__((visibility("default")))
const lmsa_result* lmsa_bridge_apply(const char* filter_name, const lmsa_layer* layers, int32_t n_layers,
		int32_t current, const lmsa_param* params, int32_t n_params)
{
	ResultHolder* h = new ResultHolder();
	h->r.owner = h;
	try {
		std::vector<lmsa::LayerData> in;
		for (int32_t i = 0; i < n_layers; ++i)
			in.push_back(lmsa::layerFromC(layers[i]));
		std::vector<std::pair<std::string, lmsa::ParamValue>> ps;
		for (int32_t i = 0; i < n_params; ++i) {
			lmsa::ParamValue v;
			switch (params[i].kind) {
			case LMSA_PARAM_BOOL: v.kind = lmsa::ParamValue::Bool; v.b = params[i].i != 0; break;
			case LMSA_PARAM_INT: v.kind = lmsa::ParamValue::Int; v.i = params[i].i; break;
			case LMSA_PARAM_FLOAT: v.kind = lmsa::ParamValue::Float; v.f = params[i].f; break;
			default: v.kind = lmsa::ParamValue::String; v.s = params[i].s ? params[i].s : ""; break;
			}
			ps.emplace_back(params[i].name, v);
		}
		h->result = lmsa::applyOnArrays(filter_name, in, current, ps);
		h->log = h->result.log;
		h->r.log = h->log.c_str();
		h->r.current = h->result.current;
		h->layers.reset(new lmsa::CLayers(h->result.layers));
		h->r.layers = h->layers->layers.data();
		h->r.n_layers = (int32_t) h->layers->layers.size();
		h->r.ok = 1;
	}
	catch (const std::exception& e) {
		h->error = e.what();
		h->r.error = h->error.c_str();
		h->r.ok = 0;
	}
	return &h->r;
}

extern "C" __attribute__((visibility("default")))
const lmsa_result* lmsa_bridge_registry_json(void)
{
	ResultHolder* h = new ResultHolder();
	h->r.owner = h;
	h->text = lmsa::registryTableJson(&h->error);
	h->r.text = h->text.c_str();
	h->r.error = h->error.c_str();
	h->r.ok = h->text.empty() ? 0 : 1;
	return &h->r;
}

extern "C" __attribute__((visibility("default")))
void lmsa_bridge_release(const lmsa_result* result)
{
	if (result)
		delete static_cast<ResultHolder*>(result->owner);
}
