// MeshLab filter plugin exposing lazyrig's LMSA filters (Filters > Other > "LMSA: ...").
// The filter table (names, display names, parameters, defaults) is generated at build time from
// lazyrig.meshlab.registry; applying a filter hands the layers to lazyrig over Python.
#ifndef LMSA_FILTER_LMSA_H
#define LMSA_FILTER_LMSA_H

#include <vector>

#include <common/plugins/interfaces/filter_plugin.h>

class FilterLmsaPlugin : public QObject, public FilterPlugin
{
	Q_OBJECT
	MESHLAB_PLUGIN_IID_EXPORTER(FILTER_PLUGIN_IID)
	Q_INTERFACES(FilterPlugin)

public:
	FilterLmsaPlugin();

	QString pluginName() const override;
	QString vendor() const override;
	QString filterName(ActionIDType filter) const override;
	QString pythonFilterName(ActionIDType filter) const override;
	QString filterInfo(ActionIDType filter) const override;
	FilterClass getClass(const QAction* a) const override;
	FilterArity filterArity(const QAction* a) const override;
	int getPreConditions(const QAction* a) const override;
	int postCondition(const QAction* a) const override;
	RichParameterList initParameterList(const QAction* a, const MeshModel& m) override;
	std::map<std::string, QVariant> applyFilter(
			const QAction* action,
			const RichParameterList& parameters,
			MeshDocument& md,
			unsigned int& postConditionMask,
			vcg::CallBackPos* cb) override;

	struct ParamDef {
		QString name, kind, label, description;
		QVariant defaultValue;
		QStringList choices, extensions;
	};
	struct FilterDef {
		QString name, displayName, description;
		std::vector<ParamDef> params;
	};

private:
	const FilterDef& def(ActionIDType id) const;
	void checkRegistryOnce();

	std::vector<FilterDef> defs;
	QString tableDigest;
	bool registryChecked = false;
};

#endif
