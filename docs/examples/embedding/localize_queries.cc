// Localizes the queries of a Q.json against a map and writes their R.json:
// what `ugs-loc --config default --seed 1` does, as a program of one's own
// built against the installed package (docs/localization.md, "Building
// against the installed package").
//
//   localize_queries MAP Q.json R.json
#include <exception>
#include <iostream>
#include <ugs/formats/queries.h>
#include <ugs/formats/results.h>
#include <ugs/localizer.h>
#include <ugs/version.h>

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: localize_queries MAP Q.json R.json (ugs " << UGS_VERSION_STRING << ")\n";
    return 2;
  }
  try {
    // Build once per map; LocalizeQuery (and Refine) may then be called from
    // several threads at once.
    const ugs::Localizer localizer = ugs::Localizer::FromFile(argv[1]);
    ugs::LocalizeOptions options = ugs::NamedLocalizeConfig("default");
    options.seed = 1;
    ugs::ResultSet results;
    results.config = "default";
    results.map = argv[1];
    results.seed = options.seed;
    for (const ugs::Query& query : ugs::ReadQueries(argv[2]).queries) {
      // Reads the photo, undistorts it and refines the priors (none: from
      // the map's retrieval index); an unreadable photo fails the query.
      const ugs::LocalizeResult result = ugs::LocalizeQuery(localizer, query, options);
      std::cout << query.name << ": " << ugs::QueryStatusName(result.status) << ", " << result.num_inliers
                << " inliers" << (result.reason.empty() ? "" : " (" + result.reason + ")") << "\n";
      results.results.push_back(ugs::ToQueryResult(query.name, result));
    }
    ugs::WriteResults(argv[3], results);
  } catch (const std::exception& e) {  // an unreadable map or Q.json: the message names the file
    std::cerr << "localize_queries: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
