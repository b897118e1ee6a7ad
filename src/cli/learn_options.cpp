#include "learn_options.hpp"

#include "bpql/tabular/learn_settings.hpp"
#include "option_rows.hpp"

namespace po = boost::program_options;

namespace bpql::cli {

void AddLearnOptions(po::options_description& desc, const LearnArgs& args) {
  AddOptionRows(LearnSettingRows(), args, &desc);
}

Status ApplyLearnOptions(const po::variables_map& vm, LearnArgs* args) {
  BPQL_RETURN_IF_ERROR(ApplyOptionRows(LearnSettingRows(), vm, args));
  BPQL_RETURN_IF_ERROR(CheckOptionRanges(LearnSettingRows(), *args));
  FinishLearnSettings(args);
  return Status::Ok();
}

}  // namespace bpql::cli
